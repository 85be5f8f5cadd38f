// Meshes: BVH against brute force, watertightness on shared edges and vertices, inside
// intervals against analytic chords, and bad mesh files.
#include "density/field.h"
#include "march/integrator.h"
#include "mesh/mesh.h"

#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

using namespace vdbm;

namespace {

std::vector<MeshHit> bvhHits(const MeshBoundsView& v, const Ray& ray)
{
    std::vector<MeshHit> hits;
    const ShearedRay r(ray);
    float t = 0.0f;
    uint32_t id = 0xffffffffu;
    MeshHit h;
    while (v.nextHit(r, t, id, kInf, h)) {
        hits.push_back(h);
        t = h.t, id = h.tri;
    }
    return hits;
}

Vec3 randomDir(std::mt19937& rng)
{
    std::normal_distribution<float> n;
    for (;;) {
        const Vec3 d(n(rng), n(rng), n(rng));
        if (dot(d, d) > 1e-6f) return normalize(d);
    }
}

Vec3 vertex(const TriangleMesh& m, size_t tri, int k) { return m.vertices[m.indices[3 * tri + k]]; }

struct Case {
    const char* name;
    TriangleMesh mesh;
};

std::vector<Case> meshes()
{
    std::vector<Case> c;
    c.push_back({"icosphere", makeIcosphere(Vec3(0.1f, -0.2f, 0.3f), 1.3f, 3)});
    c.push_back({"cube", makeCube(Vec3(-1, -0.5f, -0.7f), Vec3(1, 0.8f, 0.9f))});
    c.push_back({"uvsphere", makeUvSphere(Vec3(0), 1.0f, 24, 48)});
    TriangleMesh two = makeIcosphere(Vec3(-1.5f, 0, 0), 1.0f, 2);
    const TriangleMesh b = makeIcosphere(Vec3(1.2f, 0.3f, 0), 0.8f, 2);
    const uint32_t base = uint32_t(two.vertices.size());
    two.vertices.insert(two.vertices.end(), b.vertices.begin(), b.vertices.end());
    for (uint32_t i : b.indices) two.indices.push_back(base + i);
    c.push_back({"two spheres", two});
    return c;
}

}  // namespace

TEST(Mesh, GeneratedMeshesAreClosed)
{
    for (const Case& c : meshes()) {
        const MeshReport r = analyzeMesh(c.mesh);
        EXPECT_TRUE(r.closed()) << c.name << ": " << r.boundaryEdges << " boundary edges";
        EXPECT_TRUE(r.manifold()) << c.name;
    }
    TriangleMesh open = makeCube(Vec3(0), Vec3(1));
    open.indices.resize(open.indices.size() - 3);
    const MeshReport r = analyzeMesh(open);
    EXPECT_FALSE(r.closed());
    EXPECT_EQ(r.boundaryEdges, 3u);
}

// 1e5 random rays over the meshes (origins around and inside them): the BVH's ordered
// crossings equal brute force's, t and triangle id.
TEST(Mesh, BvhEqualsBruteForce)
{
    std::mt19937 rng(17);
    std::uniform_real_distribution<float> u(-2.5f, 2.5f);
    size_t rays = 0, hits = 0;
    for (const Case& c : meshes()) {
        const MeshBvh bvh = buildBvh(c.mesh);
        const MeshBoundsView v = bvh.view();
        const int count = c.mesh.triangleCount() > 2000 ? 20000 : 30000;
        for (int i = 0; i < count; ++i, ++rays) {
            const Ray ray{Vec3(u(rng), u(rng), u(rng)), randomDir(rng)};
            const std::vector<MeshHit> want = allHits(c.mesh, ray, 0.0f, kInf);
            const std::vector<MeshHit> got = bvhHits(v, ray);
            ASSERT_EQ(got.size(), want.size()) << c.name << " ray " << i;
            for (size_t k = 0; k < want.size(); ++k) {
                EXPECT_EQ(got[k].t, want[k].t);
                EXPECT_EQ(got[k].tri, want[k].tri);
            }
            hits += want.size();
        }
    }
    EXPECT_GE(rays, 100000u);
    EXPECT_GT(hits, rays / 10);  // the rays do cross the meshes
}

// Rays aimed exactly at vertices, at points on shared edges and at edge midpoints from outside
// a convex closed mesh cross it exactly twice (or, grazing, zero times): never once, never three
// times: no miss and no double count.
TEST(Mesh, WatertightOnEdgesAndVertices)
{
    std::mt19937 rng(5);
    for (const Case& c : meshes()) {
        if (std::string(c.name) == "two spheres") continue;  // not convex
        const MeshBvh bvh = buildBvh(c.mesh);
        const MeshBoundsView v = bvh.view();
        size_t even = 0, twice = 0;
        for (size_t t = 0; t < c.mesh.triangleCount(); ++t)
            for (int k = 0; k < 3; ++k) {
                const Vec3 a = vertex(c.mesh, t, k), b = vertex(c.mesh, t, (k + 1) % 3);
                for (const float f : {0.0f, 0.5f, 0.25f}) {
                    const Vec3 target = a + (b - a) * f;
                    const Vec3 origin = randomDir(rng) * 6.0f;
                    // Axis-aligned rays too: exact zero edge functions come from those.
                    const Ray rays[2] = {{origin, normalize(target - origin)},
                                         {Vec3(target.x, target.y, 7.0f), Vec3(0, 0, -1)}};
                    for (const Ray& ray : rays) {
                        const size_t n = bvhHits(v, ray).size();
                        ASSERT_EQ(n % 2, 0u)
                            << c.name << " tri " << t << " edge " << k << " f " << f;
                        ASSERT_LE(n, 2u) << c.name << " tri " << t << " edge " << k;
                        ++even;
                        twice += n == 2;
                    }
                }
            }
        EXPECT_GT(twice, even / 2) << c.name;  // most hit (axis rays graze cube faces)
    }
}

namespace {
double insideLength(const MeshBoundsView& v, const Ray& r, float tmin, float tmax)
{
    double sum = 0.0;
    v.insideIntervals(r, tmin, tmax, [&](const Interval& i) {
        EXPECT_LT(i.t0, i.t1);
        sum += double(i.length);
        return true;
    });
    return sum;
}
}  // namespace

// Inside intervals of a cube mesh equal the box chord; of sphere meshes the analytic chord
// within the tessellation's error (the sagitta r (1 - cos(edge/2r)) at both ends); also for
// rays starting inside.
TEST(Mesh, InsideIntervalsMatchChords)
{
    std::mt19937 rng(9);
    std::uniform_real_distribution<float> u(-2.0f, 2.0f);
    const Bounds box{Vec3(-1, -0.5f, -0.7f), Vec3(1, 0.8f, 0.9f)};
    const MeshBvh cube = buildBvh(makeCube(box.lo, box.hi));
    const TriangleMesh ico = makeIcosphere(Vec3(0), 1.0f, 5);
    const MeshBvh sphere = buildBvh(ico);
    // Longest edge of the icosphere bounds its distance from the true sphere.
    float edge = 0.0f;
    for (size_t t = 0; t < ico.triangleCount(); ++t)
        for (int k = 0; k < 3; ++k)
            edge = std::max(edge, length(vertex(ico, t, k) - vertex(ico, t, (k + 1) % 3)));
    const float sag = 1.0f - std::cos(edge);  // generous: sagitta of an edge, not half an edge
    for (int i = 0; i < 20000; ++i) {
        const Ray ray{Vec3(u(rng), u(rng), u(rng)) * (i % 2 ? 1.5f : 0.4f), randomDir(rng)};
        Interval want;
        const double boxChord = clipRay(ray, box, 0.0f, kInf, want) ? want.length : 0.0;
        EXPECT_NEAR(insideLength(cube.view(), ray, 0.0f, kInf), boxChord, 2e-6 * (1 + boxChord));
        const double sphereChord =
            clipSphere(ray, Vec3(0), 1.0f, 0.0f, kInf, want) ? want.length : 0.0;
        const double got = insideLength(sphere.view(), ray, 0.0f, kInf);
        // A chord near tangency changes fast with the radius: compare against the chords of
        // the spheres of radius 1 and 1 - sag.
        Interval inner;
        const double innerChord =
            clipSphere(ray, Vec3(0), 1.0f - sag, 0.0f, kInf, inner) ? inner.length : 0.0;
        EXPECT_LE(got, sphereChord + 1e-5) << i;
        EXPECT_GE(got, innerChord - 1e-5) << i;
    }
}

TEST(Mesh, LoadsAssimpTestModels)
{
    const std::string dir = "/usr/share/assimp/models/";
    if (!std::filesystem::exists(dir + "OBJ/WusonOBJ.obj"))
        GTEST_SKIP() << "assimp-testmodels is not installed";
    for (const char* f : {"OBJ/WusonOBJ.obj", "PLY/Wuson.ply", "STL/Wuson.stl", "OBJ/spider.obj",
                          "OBJ/box.obj", "PLY/cube.ply", "STL/Spider_binary.stl"}) {
        const TriangleMesh m = loadMesh(dir + f);
        const MeshReport r = analyzeMesh(m);
        EXPECT_GT(r.triangles, 10u) << f;
        EXPECT_LT(r.bounds.lo.x, r.bounds.hi.x) << f;
        const MeshBvh bvh = buildBvh(m);
        EXPECT_GT(bvh.nodes.size(), 0u);
    }
    EXPECT_TRUE(analyzeMesh(loadMesh(dir + "OBJ/box.obj")).closed());
    EXPECT_FALSE(analyzeMesh(loadMesh(dir + "STL/sphereWithHole.stl")).closed());
}

// Every file of assimp's invalid/ folder, and empty, NaN and degenerate meshes: an error that
// names the file, never a crash.
TEST(Mesh, BadMeshesGiveClearErrors)
{
    const std::string dir = "/usr/share/assimp/models/invalid/";
    if (!std::filesystem::exists(dir)) GTEST_SKIP() << "assimp-testmodels is not installed";
    size_t files = 0;
    for (const auto& e : std::filesystem::directory_iterator(dir)) {
        if (e.path().extension() == ".txt") continue;
        ++files;
        try {
            const TriangleMesh m = loadMesh(e.path().string());
            // A file assimp reads despite its name must still be a usable mesh.
            EXPECT_GT(m.triangleCount(), 0u) << e.path();
        } catch (const MeshError& err) {
            EXPECT_NE(std::string(err.what()).find(e.path().string()), std::string::npos)
                << err.what();
        }
    }
    EXPECT_GE(files, 10u);
    EXPECT_THROW(loadMesh("/nonexistent/mesh.obj"), MeshError);

    const auto tmp = std::filesystem::temp_directory_path() / "vdbmarch_mesh_test";
    std::filesystem::create_directories(tmp);
    const auto write = [&](const char* name, const char* text) {
        std::ofstream(tmp / name) << text;
        return (tmp / name).string();
    };
    const auto message = [](const std::string& path) {
        try {
            loadMesh(path);
        } catch (const MeshError& e) {
            return std::string(e.what());
        }
        return std::string("no error");
    };
    // A binary STL with a NaN coordinate (assimp's OBJ reader turns "nan" into 0).
    const std::string nan = (tmp / "nan.stl").string();
    {
        std::ofstream f(nan, std::ios::binary);
        const std::string header(80, ' ');
        f.write(header.data(), 80);
        const uint32_t one = 1;
        f.write(reinterpret_cast<const char*>(&one), 4);
        const float tri[12] = {0, 0, 1, 0, 0, 0, 1, 0, 0, std::nanf(""), 1, 0};
        f.write(reinterpret_cast<const char*>(tri), sizeof tri);
        const uint16_t attr = 0;
        f.write(reinterpret_cast<const char*>(&attr), 2);
    }
    EXPECT_NE(message(nan).find("not finite"), std::string::npos) << message(nan);
    const std::string flat = write("flat.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\nf 1 1 2\n");
    EXPECT_NE(message(flat).find("non-zero area"), std::string::npos) << message(flat);
    const std::string none = write("points.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\n");
    EXPECT_NE(message(none).find(none), std::string::npos) << message(none);
    size_t dropped = 0;
    TriangleMesh m = makeCube(Vec3(0), Vec3(1));
    m.indices.insert(m.indices.end(), {0u, 1u, 1u});
    EXPECT_EQ(cleanMesh(m, "cube", &dropped).triangleCount(), 12u);
    EXPECT_EQ(dropped, 1u);
}

/// Binary PLYs cut short (one crashed Debian's assimp): refused naming the file, or read whole
/// enough to be a mesh; the isolated reader keeps a crash out of this process.
TEST(Mesh, TruncatedBinaryPlysAreContained)
{
    const std::string src = "/usr/share/assimp/models/PLY/cube_binary.ply";
    if (!std::filesystem::exists(src)) GTEST_SKIP() << "assimp-testmodels is not installed";
    std::ifstream in(src, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), {});
    const auto path = std::filesystem::temp_directory_path() /
                      ("vdbmarch-cut-" + std::to_string(::getpid()) + ".ply");
    for (size_t cut : {bytes.size() / 4, bytes.size() / 2, bytes.size() - 3}) {
        std::ofstream(path, std::ios::binary) << bytes.substr(0, cut);
        try {
            EXPECT_GT(loadMesh(path.string()).triangleCount(), 0u) << cut;
        } catch (const MeshError& e) {
            EXPECT_EQ(std::string(e.what()).rfind(path.string() + ": ", 0), 0u) << e.what();
        }
    }
    std::filesystem::remove(path);
}

/// A 180-byte ASCII PLY the fuzzer made, on which Debian's assimp loops for good: the isolated
/// reader stops it after its 10 s, and the file is refused as corrupt.
TEST(Mesh, APlyThatHangsAssimpIsRefusedInTime)
{
    const auto path = std::filesystem::temp_directory_path() /
                      ("vdbmarch-hang-" + std::to_string(::getpid()) + ".ply");
    std::ofstream(path, std::ios::binary)
        << "ply\nformat ascii 1.0   \xa0      \nelement vertex 8          \nproperty float32 x  "
           "       \nproperty float32 y         \nproperty float32 z         \nelement face 6  "
           "\x9d   2 6 7 3\n4 3 7 4 0\n";
    try {
        loadMesh(path.string());
        ADD_FAILURE() << "the file was read";
    } catch (const MeshError& e) {
        EXPECT_EQ(std::string(e.what()),
                  path.string() + ": corrupt mesh file (the reader did not finish in 10 s)");
    }
    std::filesystem::remove(path);
}

// A homogeneous medium bounded by a closed mesh: the integrator's transmittance equals
// exp(-sigma_t * sum of the inside intervals' lengths), for every attenuation variant, on rays
// from outside and from inside, through one mesh and through two disjoint ones.
TEST(Mesh, BoundedHomogeneousMediumMatchesIntervalLengths)
{
    FieldLeaf box;
    box.kind = FieldKind::ConstantBox;
    box.box.box = Bounds{Vec3(-3.0f), Vec3(3.0f)};
    box.box.density = 1.0f;
    DensitySpec spec;
    spec.leaves.push_back(box);
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> u(-2.5f, 2.5f);
    for (const Case& c : meshes()) {
        int crossing = 0;
        const MeshBvh bvh = buildBvh(c.mesh);
        spec.hasBounds = true;
        spec.bounds = bvh.view();
        SceneView view;
        view.medium.sigmaA = Vec3(0.0f);
        view.medium.sigmaS = Vec3(0.7f, 1.1f, 1.3f);
        view.march.steps = 7;
        dispatchField(spec, [&](const auto& field) {
            const auto& density = makeSampler(field);
            for (int i = 0; i < 2000; ++i) {
                // Half the rays aimed at a point near the centre, so most cross the mesh.
                const Vec3 o(u(rng), u(rng), u(rng));
                const Vec3 aim = Vec3(u(rng), u(rng), u(rng)) * 0.3f;
                const Ray ray{o, i % 2 ? normalize(aim - o) : randomDir(rng)};
                const double len = insideLength(bvh.view(), ray, 0.0f, kInf);
                crossing += len > 0.0;
                dispatchAttenuation(Attenuation(i % 4), [&](auto a) {
                    const RaySample r =
                        marchRay<decltype(a)::value>(density, view, ray, 1u, NoInscatter{});
                    for (int ch = 0; ch < 3; ++ch) {
                        const double want = std::exp(-double(view.medium.sigmaS[ch]) * len);
                        EXPECT_NEAR(r.transmittance[ch], want, 1e-5 * want + 1e-7)
                            << c.name << " ray " << i << " variant " << (i % 4);
                    }
                    // Steps per interval: the sample count is a multiple of 7.
                    EXPECT_EQ(r.primarySamples % 7, 0u);
                    return 0;
                });
            }
            return 0;
        });
        EXPECT_GT(crossing, 500) << c.name;  // the aimed rays mostly pass through the medium
    }
}
