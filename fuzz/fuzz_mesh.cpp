// Meshes: read by assimp in an isolated child, then welded, cleaned and put in a BVH here. Any
// bytes (as OBJ, PLY or STL, picked by the first byte) load or are refused with a MeshError.
#include "fuzz/fuzz_input.h"
#include "mesh/mesh.h"

#include <cstdint>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    if (size == 0) return 0;
    static const char* kExtensions[] = {"obj", "ply", "stl"};
    const std::string path = vdbm::writeFuzzInput(data + 1, size - 1, kExtensions[data[0] % 3]);
    try {
        const vdbm::TriangleMesh mesh = vdbm::loadMesh(path);
        vdbm::analyzeMesh(mesh);
        vdbm::buildBvh(mesh);
    } catch (const vdbm::MeshError&) {
    }
    return 0;
}
