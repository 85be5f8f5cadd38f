# Meshes that bound media: assimp loading and the SAH BVH build. Traversal (bvh.h) is
# header-only host/device code that density/ and the kernels include.
find_package(assimp REQUIRED)
add_library(vdbmarch_mesh STATIC mesh.cpp bvh_build.cpp)
target_link_libraries(vdbmarch_mesh PUBLIC vdbmarch_core TBB::tbb PRIVATE assimp::assimp)
