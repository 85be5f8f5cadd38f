find_package(GTest REQUIRED)
include(GoogleTest)

add_executable(vdbmarch_tests
  test_transmittance.cpp
  test_integrator.cpp
  test_density.cpp
  test_scene.cpp
  test_cli.cpp
  test_volume.cpp
  test_mesh.cpp
  test_extremes.cpp
  test_estimators.cpp
  test_outputs.cpp
  test_isolate.cpp
  test_emission.cpp
  test_path.cpp
  test_environment.cpp
  test_chart.cpp
  test_layers.cpp
  main.cpp)
find_package(OpenVDB REQUIRED)
target_link_libraries(vdbmarch_tests PRIVATE vdbmarch_cli vdbmarch_volume vdbmarch_mesh OpenVDB::openvdb GTest::gtest)
target_compile_definitions(vdbmarch_tests PRIVATE
  VDBMARCH_EXE="$<TARGET_FILE:vdbmarch>"
  VDBMARCH_DATA="${PROJECT_SOURCE_DIR}/data")
add_dependencies(vdbmarch_tests vdbmarch)
gtest_discover_tests(vdbmarch_tests DISCOVERY_TIMEOUT 60)

# GPU tests: a separate binary (without the cli library, so it stays small enough to carry to the
# GPU machine) that skips every test, saying why, where no CUDA device is present.
if(VDBMARCH_CUDA)
  add_executable(vdbmarch_gpu_tests test_gpu.cpp gpu_harness.cu main.cpp)
  target_compile_options(vdbmarch_gpu_tests PRIVATE $<$<COMPILE_LANGUAGE:CUDA>:--expt-relaxed-constexpr --fmad=false>)
  target_link_libraries(vdbmarch_gpu_tests PRIVATE vdbmarch_march vdbmarch_volume vdbmarch_mesh GTest::gtest)
  target_compile_definitions(vdbmarch_gpu_tests PRIVATE VDBMARCH_DATA="${PROJECT_SOURCE_DIR}/data")
  gtest_discover_tests(vdbmarch_gpu_tests DISCOVERY_TIMEOUT 60)
endif()

# The render command over MPI ranks (tests/mpi.sh), or one test that skips saying why.
if(VDBMARCH_MPI)
  foreach(case frame sequence bad killed)
    add_test(NAME mpi.${case}
      COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/mpi.sh ${case} $<TARGET_FILE:vdbmarch> ${PROJECT_SOURCE_DIR}/data)
    set_tests_properties(mpi.${case} PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)
  endforeach()
else()
  add_test(NAME mpi.skipped COMMAND ${CMAKE_COMMAND} -E echo
    "MPI tests skipped: this build has no MPI (install libopenmpi-dev openmpi-bin)")
  set_tests_properties(mpi.skipped PROPERTIES SKIP_REGULAR_EXPRESSION "MPI tests skipped")
endif()
