// Triangle meshes that bound a medium: loading (OBJ, PLY, STL and whatever else assimp reads),
// welding, the closed/manifold check, and the BVH the integrator traverses (bvh.h).
#pragma once

#include "mesh/bvh.h"

#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace vdbm {

/// A mesh file that cannot be used; the message names the file and the problem.
class MeshError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

/// Indexed triangles with welded vertices (equal positions share one index).
struct TriangleMesh {
    std::vector<Vec3> vertices;
    std::vector<uint32_t> indices;  ///< three per triangle
    size_t triangleCount() const { return indices.size() / 3; }
};

/// What the loader found: counts, bounds, and edge use (closed: every edge used by exactly two
/// triangles; manifold: none used by more than two).
struct MeshReport {
    size_t triangles = 0, vertices = 0;
    size_t degenerateDropped = 0;  ///< zero-area triangles removed
    size_t boundaryEdges = 0;      ///< used once
    size_t nonManifoldEdges = 0;   ///< used three or more times
    Bounds bounds;
    bool closed() const { return boundaryEdges == 0 && nonManifoldEdges == 0; }
    bool manifold() const { return nonManifoldEdges == 0; }
};

/// Row-major 3x4 affine map applied to vertices (identity by default).
struct Affine {
    float m[12] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
    Vec3 apply(Vec3 p) const
    {
        return {m[0] * p.x + m[1] * p.y + m[2] * p.z + m[3],
                m[4] * p.x + m[5] * p.y + m[6] * p.z + m[7],
                m[8] * p.x + m[9] * p.y + m[10] * p.z + m[11]};
    }
};

/// Reads a mesh file through assimp: triangulated, welded, degenerate triangles dropped,
/// transformed by `toWorld`. Throws MeshError: unreadable file, no triangles, non-finite vertices.
/// `dropped`, when given, receives the number of degenerate triangles removed.
TriangleMesh loadMesh(const std::string& path, const Affine& toWorld = {},
                      size_t* dropped = nullptr);

/// Welds equal positions, drops zero-area and repeated-vertex triangles; counts what it dropped.
/// Throws MeshError (naming `what`) on non-finite vertices or when no triangle is left.
TriangleMesh cleanMesh(TriangleMesh mesh, const std::string& what, size_t* dropped = nullptr);

MeshReport analyzeMesh(const TriangleMesh& mesh);

/// The BVH in host memory; `view()` is what the integrator reads (host pointers).
struct MeshBvh {
    std::vector<BvhNode> nodes;
    std::vector<float> verts;  ///< 9 per triangle, leaf order
    std::vector<uint32_t> triIds;
    int depth = 0;
    MeshBoundsView view() const;
};

/// Binned SAH build (16 bins per axis, leaves of up to 4 triangles, TBB for large meshes).
MeshBvh buildBvh(const TriangleMesh& mesh);

/// Test and benchmark meshes: an icosphere of `subdivisions` (20 * 4^s triangles), a cube, a
/// UV sphere; all closed, outward facing.
TriangleMesh makeIcosphere(Vec3 center, float radius, int subdivisions);
TriangleMesh makeCube(Vec3 lo, Vec3 hi);
TriangleMesh makeUvSphere(Vec3 center, float radius, int rings, int segments);

/// Brute force: every crossing of the ray with t in (tmin, tmax], sorted by (t, triangle id).
std::vector<MeshHit> allHits(const TriangleMesh& mesh, const Ray& ray, float tmin, float tmax);

}  // namespace vdbm
