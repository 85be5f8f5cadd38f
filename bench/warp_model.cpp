// Warp model: where the CUDA kernels' lanes and SM slots would wait, estimated on the CPU from
// the rays of the render benchmark's scene (bench/bench_scene.h), to tell a small frame's two
// suspected losses apart before any device time is spent on them (bench/NOTES.md).
//
//   vdbmarch_warp_model [--grid FILE] [--steps N] [--shadow N] [--lights N] [--sms N]
//                       [--warps-per-sm N] [--lanes G | --segments G
//                       [--split equal|balanced|planned]]
//                       [WxH ...]
//
// Each pixel's cost is the density samples its ray takes on the CPU (primary + shadow, the
// integrator the kernels run), plus one. Pixels are grouped as the inline kernel launch groups
// them (render_cuda.cu): 8 x 4 tiles a warp, tiles in row-major order, four warps a block of
// 128 threads, bands of 2^20 threads launched one after another. Model, stated so that it can be
// wrong: a warp runs until its busiest lane ends (cost: the largest of its lanes'); a block
// holds its SM slot until its last warp ends; blocks go to the first free slot in launch order;
// a warp's speed does not depend on how many others share its SM. It prints three efficiencies
// (1 = nothing lost) whose product is the share of the device's lane-time that does work:
//   lanes:  lane costs / (32 x warp costs)       (SIMT divergence within a warp)
//   blocks: warp costs / (4 x block costs)       (a block's warps waiting for its slowest)
//   drain:  (block costs / slots) / makespan     (slots idle while the last blocks run)
// and the drain with one-warp blocks, and with the costliest blocks launched first.
//
// Caveat, measured (run 15, docs/results/gpu-render-bench-2026-12-16-run15.md): samples are not
// a lane's time. --lanes models lanes sharing a pixel's shadow samples (a split built, timed and
// reverted): it predicted 1.4-2.2x at 480x270, and the device gave 0.56-1.07x; what a lane does
// not share (the primary walk, each shadow ray's set-up and majorant walk), left out here, must
// then be most of its time. The model says where samples wait; a warp's clock on the device says
// where time does.
//
// --segments G models the split of a pixel's primary ray over G lanes (bench/NOTES.md,
// fourteenth session; built in the fifteenth as `--shadow-strategy split`): a first pass in
// which each lane reads 1/G of the ray's primary samples, then each lane marches a part of the
// ray with its lit steps' shadow rays.
// --split equal (default) gives lane g the g-th equal part of the ray's marched span; --split
// balanced gives each lane an equal share of the ray's lit steps, in order (what a first pass
// can count: it knows where the lit steps are, not what their shadow rays will cost). A lane's
// primary samples in a part are its lit steps and an equal share of the ray's empty samples
// (where the skipped samples lie is not known here). --split planned runs the split as built
// (march/split_host.h: integrator.h's first pass, planSplit and the lanes' marches): a lane's
// cost is its own samples, primary and shadow, and 1/G of the ray's primary samples for its
// first pass. No cutoff (the benchmark's scene has none), so the counts are the same for every
// attenuation variant: the incremental one runs.
#include "bench/bench_scene.h"
#include "density/field.h"
#include "march/integrator.h"
#include "march/split_host.h"
#include "volume/volume.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <numeric>
#include <queue>
#include <string>
#include <vector>

using namespace vdbm;
using namespace vdbm::bench;

namespace {

constexpr int kTileW = 8, kTileH = 4, kWarp = 32;

/// Each lane's cost in the kernels' order, `lanes` lanes a pixel (padding pixels cost 0):
/// f(density, view, x, y, cost) fills pixel (x, y)'s `lanes` costs.
template <class F>
std::vector<double> tiledCosts(const DensitySpec& spec, const RenderJob& job, int lanes, F&& f)
{
    const int tilesX = (job.width + kTileW - 1) / kTileW,
              tilesY = (job.height + kTileH - 1) / kTileH;
    std::vector<double> cost(size_t(tilesX) * tilesY * kWarp * lanes, 0.0);
    dispatchField(spec, [&](const auto& field) {
        const SceneView view = makeSceneView(job, job.lights.data());
        tbb::parallel_for(0, tilesX * tilesY, [&](int tile) {
            const auto& density = makeSampler(field);
            for (int within = 0; within < kWarp; ++within) {
                const int x = (tile % tilesX) * kTileW + within % kTileW;
                const int y = (tile / tilesX) * kTileH + within / kTileW;
                if (x >= job.width || y >= job.height) continue;
                f(density, view, x, y, &cost[(size_t(tile) * kWarp + within) * lanes]);
            }
        });
    });
    return cost;
}

/// Each lane's samples + 1, with `lanes` lanes a pixel that all walk its primary ray and share
/// its shadow samples evenly (the split modelled by --lanes, built and reverted after run 15;
/// 1: the inline kernel, a lane a pixel).
std::vector<double> laneCosts(const DensitySpec& spec, const RenderJob& job, int lanes)
{
    return tiledCosts(
        spec, job, lanes,
        [&](const auto& density, const SceneView& view, int x, int y, double* lane) {
            dispatchEstimator(job.march, [&](auto a, auto e) {
                dispatchLights(view.lightCount, [&](auto lights) {
                    const PixelSample p = shadePixel<decltype(a)::value, decltype(e)::value>(
                        density, view, x, y, lights);
                    for (int g = 0; g < lanes; ++g)
                        lane[g] = double(p.primarySamples) + double(p.shadowSamples) / lanes + 1.0;
                });
            });
        });
}

/// The inline light policy, recording each lit step's distance along the ray (from its origin)
/// and the shadow samples it took.
struct RecordingLights : AllLights {
    struct Step {
        float t;
        double shadow;
    };
    std::vector<Step>* steps = nullptr;
    Vec3 origin{0.0f};
    template <Attenuation A, Estimator E = Estimator::March, class Density>
    Vec3 operator()(const Density& density, const SceneView& s, Vec3 x, Vec3 rayDir, uint32_t key,
                    uint64_t& samples) const
    {
        const uint64_t before = samples;
        const Vec3 sum = AllLights::operator()<A, E>(density, s, x, rayDir, key, samples);
        steps->push_back({dot(x - origin, rayDir), double(samples - before)});
        return sum;
    }
};

/// How --segments cuts a ray: equal parts of its span, equal shares of its lit steps, or as
/// the split strategy does (planSplit).
enum class Split { Equal, Balanced, Planned };

/// Each lane's cost (samples + 1) with a pixel's primary ray split over `lanes` lanes (the
/// --segments model above).
std::vector<double> segmentCosts(const DensitySpec& spec, const RenderJob& job, int lanes,
                                 Split split)
{
    return tiledCosts(
        spec, job, lanes,
        [&](const auto& density, const SceneView& view, int x, int y, double* lane) {
            const Ray ray =
                view.camera.ray(float(x) + 0.5f, float(y) + 0.5f, view.width, view.height);
            const uint32_t key = pixelKey(x, y, 0, view.march.seed);
            if (split == Split::Planned) {
                // The lanes' primary samples add up to the ray's (no cutoff here), which the
                // first pass reads: 1/G of them a lane.
                uint64_t primary = 0;
                for (int g = 0; g < lanes; ++g) {
                    SplitLaneOnHost policy;
                    policy.lane = g;
                    policy.lanes = lanes;
                    const RaySample r =
                        marchRay<Attenuation::Incremental>(density, view, ray, key, policy);
                    lane[g] = double(r.primarySamples + r.shadowSamples) + 1.0;
                    primary += r.primarySamples;
                }
                for (int g = 0; g < lanes; ++g) lane[g] += double(primary) / lanes;
                return;
            }
            const bool balanced = split == Split::Balanced;
            float t0 = kInf, t1 = -kInf;  // the marched span: its segments' hull
            forEachSegment(density, ray, 0.0f, kInf, [&](const Interval& seg) {
                t0 = std::min(t0, seg.t0);
                t1 = std::max(t1, seg.t0 + seg.length);
                return true;
            });
            if (!(t1 > t0)) return;
            std::vector<RecordingLights::Step> steps;
            RecordingLights rec;
            rec.steps = &steps;
            rec.origin = ray.origin;
            const RaySample r = marchRay<Attenuation::Incremental>(density, view, ray, key, rec);
            const double lit = double(steps.size());
            const double emptyShare = (double(r.primarySamples) - lit) / lanes;
            const double firstPass = double(r.primarySamples) / lanes;
            for (int g = 0; g < lanes; ++g) lane[g] = firstPass + emptyShare + 1.0;
            for (size_t k = 0; k < steps.size(); ++k) {
                const float f =
                    balanced ? float(k) / float(steps.size()) : (steps[k].t - t0) / (t1 - t0);
                const int g = std::min(lanes - 1, std::max(0, int(f * float(lanes))));
                lane[g] += 1.0 + steps[k].shadow;
            }
        });
}

/// Greedy list scheduling of `jobs` (in order) onto `slots` equal slots: the makespan.
double makespan(const std::vector<double>& jobs, int slots)
{
    std::priority_queue<double, std::vector<double>, std::greater<double>> free;
    for (int i = 0; i < slots; ++i) free.push(0.0);
    double end = 0.0;
    for (double j : jobs) {
        const double start = free.top();
        free.pop();
        free.push(start + j);
        end = std::max(end, start + j);
    }
    return end;
}

/// Blocks of `warpsPerBlock` warps launched in bands of 2^20 threads, each band after the last
/// ends, onto `slots` block slots; `longestFirst` sorts each band's blocks by cost, largest first.
struct Schedule {
    double blockWork = 0.0;  ///< lane-time the blocks hold their slots: cost x warps, summed
    double span = 0.0;       ///< the bands' makespans, summed

    /// The share of the slots' lane-time (slots x warps a block over the span) the blocks fill.
    double drain(int slots, int warpsPerBlock) const
    {
        return blockWork / warpsPerBlock / slots / span;
    }
};

Schedule schedule(const std::vector<double>& warpCost, int warpsPerBlock, int slots,
                  bool longestFirst)
{
    const size_t bandWarps = (size_t(1) << 20) / kWarp;
    Schedule out;
    for (size_t first = 0; first < warpCost.size(); first += bandWarps) {
        const size_t last = std::min(warpCost.size(), first + bandWarps);
        std::vector<double> blocks;
        for (size_t w = first; w < last; w += warpsPerBlock) {
            double m = 0.0;
            for (size_t k = w; k < std::min(last, w + warpsPerBlock); ++k)
                m = std::max(m, warpCost[k]);
            blocks.push_back(m);
            out.blockWork += m * warpsPerBlock;
        }
        if (longestFirst) std::sort(blocks.begin(), blocks.end(), std::greater<double>());
        out.span += makespan(blocks, slots);
    }
    return out;
}

bool parseInt(const char* s, int& v)
{
    char* end = nullptr;
    const long n = std::strtol(s, &end, 10);
    if (end == s || *end || n < 0 || n > 100000000) return false;
    v = int(n);
    return true;
}

}  // namespace

int main(int argc, char** argv)
{
    std::string gridPath = "data/grids/cloud.vdb";
    int steps = 100, shadow = 10, lights = 1, sms = 132, warpsPerSm = 12, lanes = 1, segments = 0;
    Split split = Split::Equal;
    std::vector<std::pair<int, int>> sizes;
    for (int i = 1; i < argc; ++i) {
        int* target = !std::strcmp(argv[i], "--steps")          ? &steps
                      : !std::strcmp(argv[i], "--shadow")       ? &shadow
                      : !std::strcmp(argv[i], "--lights")       ? &lights
                      : !std::strcmp(argv[i], "--sms")          ? &sms
                      : !std::strcmp(argv[i], "--warps-per-sm") ? &warpsPerSm
                      : !std::strcmp(argv[i], "--lanes")        ? &lanes
                      : !std::strcmp(argv[i], "--segments")     ? &segments
                                                                : nullptr;
        int w = 0, h = 0;
        if (target && i + 1 < argc) {
            if (!parseInt(argv[++i], *target)) {
                std::fprintf(stderr,
                             "vdbmarch_warp_model: %s wants a whole number >= 0, not '%s'\n",
                             argv[i - 1], argv[i]);
                return 2;
            }
        } else if (!std::strcmp(argv[i], "--split") && i + 1 < argc &&
                   (!std::strcmp(argv[i + 1], "equal") || !std::strcmp(argv[i + 1], "balanced") ||
                    !std::strcmp(argv[i + 1], "planned"))) {
            ++i;
            split = !std::strcmp(argv[i], "equal")      ? Split::Equal
                    : !std::strcmp(argv[i], "balanced") ? Split::Balanced
                                                        : Split::Planned;
        } else if (!std::strcmp(argv[i], "--grid") && i + 1 < argc) {
            gridPath = argv[++i];
        } else if (std::sscanf(argv[i], "%dx%d", &w, &h) == 2 && w > 0 && h > 0) {
            sizes.emplace_back(w, h);
        } else {
            std::fprintf(stderr,
                         "usage: vdbmarch_warp_model [--grid FILE] [--steps N] [--shadow N] "
                         "[--lights N] [--sms N] [--warps-per-sm N] [--lanes G | --segments G "
                         "[--split equal|balanced|planned]] [WxH ...]\n");
            return 2;
        }
    }
    if (sizes.empty()) sizes = {{480, 270}, {1920, 1080}};
    if (sms < 1 || warpsPerSm < 4 || warpsPerSm % 4 || lanes < 1 || lanes > 32 || 32 % lanes ||
        segments > 32 || (segments > 0 && (32 % segments || lanes > 1))) {
        std::fprintf(stderr,
                     "vdbmarch_warp_model: --sms >= 1, --warps-per-sm a multiple of 4, "
                     "--lanes or --segments (not both) a power of two up to 32\n");
        return 2;
    }
    DensitySpec spec;
    try {
        auto grid = loadGrid(gridPath);
        spec.hasGrid = true;
        spec.grid = makeGridField(*grid, 1.0f, true);
        spec.gridOwner = grid;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "vdbmarch_warp_model: %s\n", e.what());
        return 1;
    }
    std::printf("grid %s, %d steps, %d shadow steps, %d lights; %d SMs x %d warps; ",
                gridPath.c_str(), steps, shadow, lights, sms, warpsPerSm);
    if (segments > 0)
        std::printf("the primary ray split over %d lanes (%s parts)\n", segments,
                    split == Split::Equal      ? "equal"
                    : split == Split::Balanced ? "balanced"
                                               : "planned");
    else
        std::printf("%d lane%s a pixel\n", lanes, lanes > 1 ? "s" : "");
    std::printf("%-10s %7s %7s %7s %7s %7s %8s %9s %9s %12s %12s\n", "res", "waves", "lanes",
                "blocks", "drain", "product", "drain 1w", "drain LPT", "critical", "span (M)",
                "longest (M)");
    for (auto [w, h] : sizes) {
        RenderJob job = benchJob(w, h, lights);
        job.march.steps = steps;
        job.march.shadowSteps = shadow;
        const std::vector<double> lane =
            segments > 0 ? segmentCosts(spec, job, segments, split) : laneCosts(spec, job, lanes);
        std::vector<double> warp(lane.size() / kWarp, 0.0);
        for (size_t i = 0; i < warp.size(); ++i)
            warp[i] = *std::max_element(lane.begin() + i * kWarp, lane.begin() + (i + 1) * kWarp);
        const double laneSum = std::accumulate(lane.begin(), lane.end(), 0.0);
        const double warpSum = std::accumulate(warp.begin(), warp.end(), 0.0);
        const int blockSlots = sms * warpsPerSm / 4;
        const Schedule four = schedule(warp, 4, blockSlots, false);
        const double d4 = four.drain(blockSlots, 4);
        const double d1 = schedule(warp, 1, sms * warpsPerSm, false).drain(sms * warpsPerSm, 1);
        const double dl = schedule(warp, 4, blockSlots, true).drain(blockSlots, 4);
        const double eLanes = laneSum / (kWarp * warpSum), eBlocks = warpSum / four.blockWork;
        // The costliest warp against the span if the device's warp slots shared all the work.
        const double ideal = warpSum / (sms * warpsPerSm);
        const double critical = *std::max_element(warp.begin(), warp.end()) / ideal;
        // The modelled span in lane-cost units (millions), comparable across --lanes.
        const double span = four.span / 1e6;
        std::printf("%-10s %7.2f %7.3f %7.3f %7.3f %7.3f %8.3f %9.3f %9.3f %12.4f %12.4f\n",
                    (std::to_string(w) + "x" + std::to_string(h)).c_str(),
                    double(warp.size()) / (sms * warpsPerSm), eLanes, eBlocks, d4,
                    eLanes * eBlocks * d4, d1, dl, critical, span,
                    *std::max_element(warp.begin(), warp.end()) / 1e6);
    }
    return 0;
}
