find_package(OpenVDB REQUIRED)
# One translation unit includes OpenVDB: it is slow to compile.
add_library(vdbmarch_volume STATIC volume.cpp)
target_include_directories(vdbmarch_volume PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(vdbmarch_volume PUBLIC vdbmarch_density vdbmarch_march TBB::tbb PRIVATE OpenVDB::openvdb)
