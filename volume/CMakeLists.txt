find_package(OpenVDB REQUIRED)
find_package(ZLIB REQUIRED)
# One translation unit includes OpenVDB: it is slow to compile.
add_library(vdbmarch_volume STATIC volume.cpp)
target_link_libraries(vdbmarch_volume PUBLIC vdbmarch_density vdbmarch_core TBB::tbb
  PRIVATE OpenVDB::openvdb ZLIB::ZLIB)
# NanoVDB's checksums, statistics and conversion run on TBB (else on half the cores' threads,
# one thread on a 2-core machine). Only volume.cpp includes NanoVDB's parallel utilities.
target_compile_definitions(vdbmarch_volume PRIVATE NANOVDB_USE_TBB)
