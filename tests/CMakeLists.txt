find_package(GTest REQUIRED)
include(GoogleTest)

add_executable(vdbmarch_tests
  test_transmittance.cpp
  test_integrator.cpp
  test_density.cpp
  test_scene.cpp
  test_cli.cpp
  test_volume.cpp)
find_package(OpenVDB REQUIRED)
target_link_libraries(vdbmarch_tests PRIVATE vdbmarch_cli vdbmarch_volume OpenVDB::openvdb GTest::gtest_main)
target_compile_definitions(vdbmarch_tests PRIVATE
  VDBMARCH_EXE="$<TARGET_FILE:vdbmarch>"
  VDBMARCH_DATA="${PROJECT_SOURCE_DIR}/data")
add_dependencies(vdbmarch_tests vdbmarch)
gtest_discover_tests(vdbmarch_tests DISCOVERY_TIMEOUT 60)
