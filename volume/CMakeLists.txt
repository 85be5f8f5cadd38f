find_package(OpenVDB REQUIRED)
# One translation unit includes OpenVDB: it is slow to compile.
add_library(vdbmarch_volume STATIC volume.cpp)
target_link_libraries(vdbmarch_volume PUBLIC vdbmarch_density vdbmarch_core TBB::tbb
  PRIVATE OpenVDB::openvdb)
