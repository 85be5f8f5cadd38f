// BVH benchmark: build time and first-hit queries per second of the SAH BVH against brute force,
// over meshes of about 1e3, 1e5 and 1e6 triangles (icospheres) and a scanned mesh, on the CPU
// (all cores) and the GPU. Writes bvh.md and bvh.csv into OUTDIR.
//
//   vdbmarch_bvh_bench OUTDIR [--mesh FILE]...
#include "bench/bvh_gpu.h"
#include "core/isolate.h"
#include "mesh/mesh.h"

#include <tbb/parallel_for.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <fstream>
#include <random>
#include <sstream>
#include <thread>

using namespace vdbm;

namespace {

double seconds(std::chrono::steady_clock::time_point t)
{
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

/// Rays from a sphere around the mesh toward random points of its bounds: most hit.
std::vector<Ray> makeRays(const Bounds& b, size_t n, uint32_t seed)
{
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    std::normal_distribution<float> g;
    const Vec3 c = (b.lo + b.hi) * 0.5f;
    const float r = length(b.hi - b.lo);
    std::vector<Ray> rays(n);
    for (Ray& ray : rays) {
        Vec3 d(g(rng), g(rng), g(rng));
        const Vec3 o = c + normalize(d) * r;
        const Vec3 target(b.lo.x + u(rng) * (b.hi.x - b.lo.x), b.lo.y + u(rng) * (b.hi.y - b.lo.y),
                          b.lo.z + u(rng) * (b.hi.z - b.lo.z));
        ray = Ray{o, normalize(target - o)};
    }
    return rays;
}

struct Row {
    std::string mesh;
    size_t triangles = 0, nodes = 0;
    int depth = 0;
    double buildS = 0, bvhCpuRate = 0, bruteCpuRate = 0, gpuRate = 0;
    std::string note;
};

}  // namespace

int main(int argc, char** argv)
{
    startIsolatedReaders();  // before TBB starts threads
    if (argc < 2) {
        std::fprintf(stderr, "usage: vdbmarch_bvh_bench OUTDIR [--mesh FILE]...\n");
        return 2;
    }
    const std::string outDir = argv[1];
    std::vector<std::pair<std::string, TriangleMesh>> meshes;
    meshes.emplace_back("icosphere s3", makeIcosphere(Vec3(0), 1.0f, 3));
    meshes.emplace_back("icosphere s6", makeIcosphere(Vec3(0), 1.0f, 6));
    meshes.emplace_back("icosphere s8", makeIcosphere(Vec3(0), 1.0f, 8));
    for (int i = 2; i < argc; ++i) {
        if (!std::strcmp(argv[i], "--mesh") && i + 1 < argc) {
            const std::string path = argv[++i];
            try {
                meshes.emplace_back(path.substr(path.find_last_of('/') + 1), loadMesh(path));
            } catch (const std::exception& e) {
                std::fprintf(stderr, "vdbmarch_bvh_bench: %s\n", e.what());
                return 1;
            }
        } else {
            std::fprintf(stderr, "vdbmarch_bvh_bench: unknown argument '%s'\n", argv[i]);
            return 2;
        }
    }
    std::vector<Row> rows;
    for (auto& named : meshes) {
        // Not a structured binding: C++17 lambdas (clang's) cannot capture one.
        const std::string& name = named.first;
        const TriangleMesh& mesh = named.second;
        Row row;
        row.mesh = name;
        row.triangles = mesh.triangleCount();
        // Best of three builds.
        MeshBvh bvh;
        row.buildS = 1e30;
        for (int rep = 0; rep < 3; ++rep) {
            const auto t0 = std::chrono::steady_clock::now();
            bvh = buildBvh(mesh);
            row.buildS = std::min(row.buildS, seconds(t0));
        }
        row.nodes = bvh.nodes.size();
        row.depth = bvh.depth;
        const MeshBoundsView view = bvh.view();
        const std::vector<Ray> rays = makeRays(analyzeMesh(mesh).bounds, 1 << 20, 11);
        std::vector<float> cpuT(rays.size());
        auto t0 = std::chrono::steady_clock::now();
        tbb::parallel_for(size_t(0), rays.size(), [&](size_t i) {
            MeshHit h;
            cpuT[i] = view.nextHit(ShearedRay(rays[i]), 0.0f, 0xffffffffu, kInf, h) ? h.t : kInf;
        });
        row.bvhCpuRate = double(rays.size()) / seconds(t0);
        // Brute force on a few rays: about 2e8 triangle tests, and it must agree.
        const size_t bruteRays = std::max<size_t>(16, size_t(2e8) / row.triangles);
        size_t mismatches = 0;
        t0 = std::chrono::steady_clock::now();
        tbb::parallel_for(size_t(0), std::min(bruteRays, rays.size()), [&](size_t i) {
            const std::vector<MeshHit> all = allHits(mesh, rays[i], 0.0f, kInf);
            const float t = all.empty() ? kInf : all.front().t;
            if (t != cpuT[i]) ++mismatches;  // counted racily; only zero matters
        });
        row.bruteCpuRate = double(std::min(bruteRays, rays.size())) / seconds(t0);
        const GpuBvhTiming gpu = gpuFirstHits(view, rays);
        if (gpu.ran) {
            row.gpuRate = double(rays.size()) / gpu.seconds;
            size_t differ = 0;
            for (size_t i = 0; i < rays.size(); ++i) differ += gpu.t[i] != cpuT[i];
            if (differ) row.note += std::to_string(differ) + " GPU hits differ from the CPU; ";
        } else {
            row.note += "GPU: " + gpu.why + "; ";
        }
        if (mismatches) row.note += "BVH and brute force DIFFER; ";
        std::fprintf(stderr, "%-16s %9zu tris  build %7.3f s  depth %2d  CPU BVH %8.3g rays/s  brute %8.3g rays/s  GPU %8.3g rays/s %s\n",
                     name.c_str(), row.triangles, row.buildS, row.depth, row.bvhCpuRate,
                     row.bruteCpuRate, row.gpuRate, row.note.c_str());
        rows.push_back(row);
    }
    char date[32];
    const std::time_t now = std::time(nullptr);
    std::strftime(date, sizeof date, "%Y-%m-%d %H:%M UTC", std::gmtime(&now));
    std::ostringstream md;
    md << "# BVH benchmark\n\n"
       << date << ", " << std::thread::hardware_concurrency()
       << " CPU threads. Written by `vdbmarch_bvh_bench` (bench/bvh_bench.cpp). First-hit queries "
          "of 2^20 rays from a sphere around each mesh toward random points of its bounds; build: "
          "best of 3; brute force: every triangle per ray (a subset of the rays, checked equal).\n\n"
       << "| mesh | triangles | nodes | depth | build s | CPU BVH rays/s | CPU brute rays/s | "
          "BVH/brute | GPU BVH rays/s | note |\n"
       << "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
    std::ofstream csv(outDir + "/bvh.csv");
    csv << "mesh,triangles,nodes,depth,build_s,cpu_bvh_rays_per_s,cpu_brute_rays_per_s,gpu_bvh_rays_per_s,note\n";
    char buf[512];
    for (const Row& r : rows) {
        std::snprintf(buf, sizeof buf, "| %s | %zu | %zu | %d | %.3f | %.3g | %.3g | %.0fx | %s | %s |\n",
                      r.mesh.c_str(), r.triangles, r.nodes, r.depth, r.buildS, r.bvhCpuRate,
                      r.bruteCpuRate, r.bvhCpuRate / r.bruteCpuRate,
                      r.gpuRate > 0 ? (std::to_string(r.gpuRate / 1e6).substr(0, 6) + " M").c_str() : "-",
                      r.note.c_str());
        md << buf;
        csv << r.mesh << ',' << r.triangles << ',' << r.nodes << ',' << r.depth << ',' << r.buildS
            << ',' << r.bvhCpuRate << ',' << r.bruteCpuRate << ',' << r.gpuRate << ',' << r.note << '\n';
    }
    std::ofstream(outDir + "/bvh.md") << md.str();
    std::printf("%s", md.str().c_str());
    return 0;
}
