// Mesh loading through assimp, welding and cleaning, edge-use analysis, generated test meshes.
#include "mesh/mesh.h"

#include "core/isolate.h"

#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <assimp/Importer.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <unordered_map>

namespace vdbm {

namespace {

struct PositionKey {
    uint32_t bits[3];
    bool operator==(const PositionKey& o) const
    {
        return bits[0] == o.bits[0] && bits[1] == o.bits[1] && bits[2] == o.bits[2];
    }
};
struct PositionHash {
    size_t operator()(const PositionKey& k) const
    {
        return (size_t(k.bits[0]) * 73856093u) ^ (size_t(k.bits[1]) * 19349663u) ^
               (size_t(k.bits[2]) * 83492791u);
    }
};

PositionKey keyOf(Vec3 p)
{
    // -0 and +0 weld together.
    const float c[3] = {p.x == 0.0f ? 0.0f : p.x, p.y == 0.0f ? 0.0f : p.y,
                        p.z == 0.0f ? 0.0f : p.z};
    PositionKey k;
    std::memcpy(k.bits, c, sizeof c);
    return k;
}

void collect(const aiScene* scene, const aiNode* node, const aiMatrix4x4& parent, TriangleMesh& out)
{
    const aiMatrix4x4 m = parent * node->mTransformation;
    for (unsigned i = 0; i < node->mNumMeshes; ++i) {
        const aiMesh* mesh = scene->mMeshes[node->mMeshes[i]];
        const uint32_t base = uint32_t(out.vertices.size());
        for (unsigned v = 0; v < mesh->mNumVertices; ++v) {
            const aiVector3D p = m * mesh->mVertices[v];
            out.vertices.push_back(Vec3(p.x, p.y, p.z));
        }
        for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
            const aiFace& face = mesh->mFaces[f];
            if (face.mNumIndices != 3) continue;  // points and lines bound nothing
            // A face naming a vertex the mesh lacks is dropped whole: keeping two of its three
            // indices would shift every later triangle.
            if (face.mIndices[0] >= mesh->mNumVertices || face.mIndices[1] >= mesh->mNumVertices ||
                face.mIndices[2] >= mesh->mNumVertices)
                continue;
            for (int k = 0; k < 3; ++k) out.indices.push_back(base + face.mIndices[k]);
        }
    }
    for (unsigned c = 0; c < node->mNumChildren; ++c) collect(scene, node->mChildren[c], m, out);
}

/// Assimp's reading, run in the isolated child: the triangles as a flat byte string (vertex
/// count, index count, vertices, indices).
std::string readWithAssimp(const std::string& path)
{
    Assimp::Importer importer;
    // Points and lines are dropped at import; only triangles bound a volume.
    importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE,
                                aiPrimitiveType_POINT | aiPrimitiveType_LINE);
    const aiScene* scene =
        // No aiProcess_JoinIdenticalVertices: it merges NaN vertices away; cleanMesh welds.
        importer.ReadFile(path, aiProcess_Triangulate | aiProcess_SortByPType);
    if (!scene || !scene->mRootNode) {
        std::string why = importer.GetErrorString();
        if (why.empty()) why = "not a mesh file assimp can read";
        while (!why.empty() && (why.back() == '\n' || why.back() == ' ')) why.pop_back();
        throw MeshError(why);
    }
    TriangleMesh raw;
    collect(scene, scene->mRootNode, aiMatrix4x4(), raw);
    const uint64_t counts[2] = {raw.vertices.size(), raw.indices.size()};
    std::string out(reinterpret_cast<const char*>(counts), sizeof counts);
    out.append(reinterpret_cast<const char*>(raw.vertices.data()),
               raw.vertices.size() * sizeof(Vec3));
    out.append(reinterpret_cast<const char*>(raw.indices.data()),
               raw.indices.size() * sizeof(uint32_t));
    return out;
}
[[maybe_unused]] const bool kMeshReaderKnown = registerIsolatedReader("assimp", readWithAssimp);

}  // namespace

TriangleMesh loadMesh(const std::string& path, const Affine& toWorld, size_t* dropped)
{
    uint64_t size = 0;
    {
        std::error_code ec;
        if (std::filesystem::is_directory(path, ec))
            throw MeshError(path + ": is a folder, not a mesh file");
        std::ifstream probe(path, std::ios::binary);
        if (!probe) throw MeshError(path + ": cannot open the file");
        probe.seekg(0, std::ios::end);
        const auto end = probe.tellg();
        if (end <= 0) throw MeshError(path + ": the file is empty");
        size = uint64_t(end);
    }
    // assimp asserts (aborts), allocates without bound or loops for good on some malformed
    // files (a 510-byte PLY): 10 s and a second per MiB are far more than a valid file takes.
    const IsolatedResult r =
        runIsolated("assimp", path, (2ull << 30) + 64 * size, unsigned(10 + size / (1 << 20)));
    if (!r.ok) {
        const bool impossible = r.error.find("bad_alloc") != std::string::npos;
        throw MeshError(path + ": " +
                        (impossible ? "corrupt mesh file (an impossible size was read)"
                                    : r.reason("mesh")));
    }
    uint64_t counts[2];
    if (r.data.size() < sizeof counts) throw MeshError(path + ": the reader's answer is short");
    std::memcpy(counts, r.data.data(), sizeof counts);
    if (r.data.size() != sizeof counts + counts[0] * sizeof(Vec3) + counts[1] * sizeof(uint32_t))
        throw MeshError(path + ": the reader's answer is malformed");
    TriangleMesh raw;
    raw.vertices.resize(counts[0]);
    raw.indices.resize(counts[1]);
    if (counts[0] == 0 || counts[1] == 0) throw MeshError(path + ": the file holds no triangles");
    std::memcpy(raw.vertices.data(), r.data.data() + sizeof counts, counts[0] * sizeof(Vec3));
    std::memcpy(raw.indices.data(), r.data.data() + sizeof counts + counts[0] * sizeof(Vec3),
                counts[1] * sizeof(uint32_t));
    for (Vec3& v : raw.vertices) v = toWorld.apply(v);
    return cleanMesh(std::move(raw), path, dropped);
}

TriangleMesh cleanMesh(TriangleMesh mesh, const std::string& what, size_t* dropped)
{
    TriangleMesh out;
    std::unordered_map<PositionKey, uint32_t, PositionHash> index;
    index.reserve(mesh.vertices.size());
    std::vector<uint32_t> remap(mesh.vertices.size());
    for (size_t i = 0; i < mesh.vertices.size(); ++i) {
        const Vec3 p = mesh.vertices[i];
        if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
            throw MeshError(what + ": vertex " + std::to_string(i) + " is not finite");
        const auto [it, added] = index.emplace(keyOf(p), uint32_t(out.vertices.size()));
        if (added) out.vertices.push_back(p);
        remap[i] = it->second;
    }
    size_t bad = 0;
    for (size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
        uint32_t v[3];
        bool valid = true;
        for (int k = 0; k < 3; ++k) {
            if (mesh.indices[t + k] >= remap.size()) {
                valid = false;
                break;
            }
            v[k] = remap[mesh.indices[t + k]];
        }
        if (valid && v[0] != v[1] && v[1] != v[2] && v[0] != v[2]) {
            const Vec3 n = cross(out.vertices[v[1]] - out.vertices[v[0]],
                                 out.vertices[v[2]] - out.vertices[v[0]]);
            valid = dot(n, n) > 0.0f;
        } else {
            valid = false;
        }
        if (!valid) {
            ++bad;
            continue;
        }
        out.indices.insert(out.indices.end(), v, v + 3);
    }
    if (dropped) *dropped = bad;
    if (out.indices.empty())
        throw MeshError(what + ": no triangle with a non-zero area (" + std::to_string(bad) +
                        " degenerate)");
    // Vertices no triangle uses are harmless; the report counts only what triangles use.
    return out;
}

MeshReport analyzeMesh(const TriangleMesh& mesh)
{
    MeshReport r;
    r.triangles = mesh.triangleCount();
    r.vertices = mesh.vertices.size();
    r.bounds = Bounds{Vec3(kInf), Vec3(-kInf)};
    std::vector<uint64_t> edges;
    edges.reserve(mesh.indices.size());
    for (size_t t = 0; t < mesh.indices.size(); t += 3)
        for (int k = 0; k < 3; ++k) {
            const uint64_t a = mesh.indices[t + k], b = mesh.indices[t + (k + 1) % 3];
            edges.push_back(a < b ? (a << 32) | b : (b << 32) | a);
            r.bounds.lo = vmin(r.bounds.lo, mesh.vertices[a]);
            r.bounds.hi = vmax(r.bounds.hi, mesh.vertices[a]);
        }
    std::sort(edges.begin(), edges.end());
    for (size_t i = 0; i < edges.size();) {
        size_t j = i;
        while (j < edges.size() && edges[j] == edges[i]) ++j;
        const size_t uses = j - i;
        if (uses == 1) ++r.boundaryEdges;
        if (uses > 2) ++r.nonManifoldEdges;
        i = j;
    }
    return r;
}

TriangleMesh makeIcosphere(Vec3 center, float radius, int subdivisions)
{
    const float p = (1.0f + std::sqrt(5.0f)) / 2.0f;
    std::vector<Vec3> v = {{-1, p, 0}, {1, p, 0}, {-1, -p, 0}, {1, -p, 0},
                           {0, -1, p}, {0, 1, p}, {0, -1, -p}, {0, 1, -p},
                           {p, 0, -1}, {p, 0, 1}, {-p, 0, -1}, {-p, 0, 1}};
    for (Vec3& x : v) x = normalize(x);
    std::vector<uint32_t> f = {0, 11, 5,  0, 5,  1, 0, 1, 7, 0, 7,  10, 0, 10, 11, 1, 5, 9, 5, 11,
                               4, 11, 10, 2, 10, 7, 6, 7, 1, 8, 3,  9,  4, 3,  4,  2, 3, 2, 6, 3,
                               6, 8,  3,  8, 9,  4, 9, 5, 2, 4, 11, 6,  2, 10, 8,  6, 7, 9, 8, 1};
    for (int s = 0; s < subdivisions; ++s) {
        std::unordered_map<uint64_t, uint32_t> mid;
        const auto middle = [&](uint32_t a, uint32_t b) {
            const uint64_t key = a < b ? (uint64_t(a) << 32) | b : (uint64_t(b) << 32) | a;
            const auto it = mid.find(key);
            if (it != mid.end()) return it->second;
            v.push_back(normalize(v[a] + v[b]));
            return mid[key] = uint32_t(v.size() - 1);
        };
        std::vector<uint32_t> next;
        next.reserve(f.size() * 4);
        for (size_t t = 0; t < f.size(); t += 3) {
            const uint32_t a = f[t], b = f[t + 1], c = f[t + 2];
            const uint32_t ab = middle(a, b), bc = middle(b, c), ca = middle(c, a);
            const uint32_t tri[12] = {a, ab, ca, b, bc, ab, c, ca, bc, ab, bc, ca};
            next.insert(next.end(), tri, tri + 12);
        }
        f.swap(next);
    }
    TriangleMesh m;
    for (const Vec3& x : v) m.vertices.push_back(center + x * radius);
    m.indices = std::move(f);
    return m;
}

TriangleMesh makeCube(Vec3 lo, Vec3 hi)
{
    TriangleMesh m;
    for (int i = 0; i < 8; ++i)
        m.vertices.push_back(Vec3(i & 1 ? hi.x : lo.x, i & 2 ? hi.y : lo.y, i & 4 ? hi.z : lo.z));
    // Outward-facing quads, two triangles each.
    const uint32_t q[6][4] = {{0, 4, 6, 2}, {1, 3, 7, 5}, {0, 1, 5, 4},
                              {2, 6, 7, 3}, {0, 2, 3, 1}, {4, 5, 7, 6}};
    for (const auto& f : q) {
        const uint32_t t[6] = {f[0], f[1], f[2], f[0], f[2], f[3]};
        m.indices.insert(m.indices.end(), t, t + 6);
    }
    return m;
}

TriangleMesh makeUvSphere(Vec3 center, float radius, int rings, int segments)
{
    TriangleMesh m;
    m.vertices.push_back(center + Vec3(0, radius, 0));
    for (int r = 1; r < rings; ++r) {
        const float th = kPi * float(r) / float(rings);
        for (int s = 0; s < segments; ++s) {
            const float ph = 2.0f * kPi * float(s) / float(segments);
            m.vertices.push_back(center + Vec3(std::sin(th) * std::cos(ph), std::cos(th),
                                               std::sin(th) * std::sin(ph)) *
                                              radius);
        }
    }
    m.vertices.push_back(center - Vec3(0, radius, 0));
    const uint32_t south = uint32_t(m.vertices.size() - 1);
    const auto at = [&](int r, int s) { return uint32_t(1 + (r - 1) * segments + s % segments); };
    for (int s = 0; s < segments; ++s) {
        m.indices.insert(m.indices.end(), {0u, at(1, s + 1), at(1, s)});
        m.indices.insert(m.indices.end(), {south, at(rings - 1, s), at(rings - 1, s + 1)});
    }
    for (int r = 1; r + 1 < rings; ++r)
        for (int s = 0; s < segments; ++s) {
            m.indices.insert(m.indices.end(), {at(r, s), at(r, s + 1), at(r + 1, s + 1)});
            m.indices.insert(m.indices.end(), {at(r, s), at(r + 1, s + 1), at(r + 1, s)});
        }
    return m;
}

std::vector<MeshHit> allHits(const TriangleMesh& mesh, const Ray& ray, float tmin, float tmax)
{
    const ShearedRay r(ray);
    std::vector<MeshHit> hits;
    for (size_t t = 0; t < mesh.triangleCount(); ++t) {
        float v[9];
        for (int k = 0; k < 3; ++k) {
            const Vec3 p = mesh.vertices[mesh.indices[3 * t + k]];
            v[3 * k] = p.x, v[3 * k + 1] = p.y, v[3 * k + 2] = p.z;
        }
        float th;
        if (intersectTriangle(r, v, tmin, tmax, th)) hits.push_back({th, uint32_t(t)});
    }
    std::sort(hits.begin(), hits.end(),
              [](const MeshHit& a, const MeshHit& b) { return hitBefore(a.t, a.tri, b.t, b.tri); });
    return hits;
}

}  // namespace vdbm
