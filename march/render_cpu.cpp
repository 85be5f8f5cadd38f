#include "march/render.h"

#include <tbb/blocked_range.h>
#include <tbb/blocked_range2d.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstring>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>

namespace vdbm {

void validateJob(const RenderJob& job)
{
    auto fail = [](const std::string& what) { throw std::invalid_argument(what); };
    if (job.width <= 0 || job.height <= 0 || job.width > 65536 || job.height > 65536)
        fail("resolution must be between 1x1 and 65536x65536");
    const MarchSettings& m = job.march;
    if (m.stepSize <= 0.0f && (m.steps < 1 || m.steps > 100000000))
        fail("steps must be between 1 and 1e8");
    if (m.shadowSteps < 0 || m.shadowSteps > 100000000)
        fail("shadow steps must be between 0 and 1e8");
    if (!(m.stepSize >= 0.0f) || !(m.shadowStepSize >= 0.0f)) fail("step sizes must be >= 0");
    if (m.spp < 1 || m.spp > 65536) fail("samples per pixel must be between 1 and 65536");
    if (!(m.cutoff >= 0.0f && m.cutoff < 1.0f)) fail("cutoff must be in [0, 1)");
    if (!(m.minDensity >= 0.0f && m.minDensity < 1e30f)) fail("min density must be >= 0 and finite");
    if (!(job.medium.g > -1.0f && job.medium.g < 1.0f)) fail("medium g must be in (-1, 1)");
    if (m.estimator == Estimator::Adaptive && !(m.stepDepth >= 1e-6f && m.stepDepth <= 100.0f))
        fail("step depth (adaptive estimator) must be between 1e-6 and 100");
    if (isTracking(m.estimator)) {
        const char* name = estimatorName(m.estimator);
        if (m.cutoff > 0.0f)
            fail(std::string(name) + " tracking is unbiased: it takes no cutoff (set cutoff 0)");
        if (m.minDensity > 0.0f)
            fail(std::string(name) + " tracking is unbiased: it takes no min density (set 0)");
    }
    if (m.estimator == Estimator::Delta) {
        const Vec3 t = job.medium.sigmaT();
        if (!(t.x == t.y && t.y == t.z))
            fail("delta tracking needs a grey medium (equal sigma_t in R, G, B); use ratio");
    }
    const Vec3 forward = job.camera.lookAt - job.camera.position;
    if (length(forward) == 0.0f) fail("camera position and lookat must differ");
    if (length(cross(normalize(forward), job.camera.up)) < 1e-6f)
        fail("camera up must not be parallel to the view direction");
    if (minComponent(job.medium.sigmaA) < 0.0f || minComponent(job.medium.sigmaS) < 0.0f)
        fail("sigma_a and sigma_s must be >= 0");
    if (job.stepLanes != 4 && job.stepLanes != 8)
        fail("step lanes (per-step and split shadow strategies) must be 4 or 8");
}

const char* strategyName(ShadowStrategy strategy)
{
    switch (strategy) {
        case ShadowStrategy::Inline:
            return "inline";
        case ShadowStrategy::PerLight:
            return "per-light";
        case ShadowStrategy::PerStep:
            return "per-step";
        case ShadowStrategy::Split:
            return "split";
        case ShadowStrategy::Auto:
            break;
    }
    return "auto";
}

ShadowPlan planShadows(const DensitySpec& density, const RenderJob& job, ShadowStrategy asked,
                       int multiprocessors)
{
    const int lights = int(job.lights.size());
    const MarchSettings& m = job.march;
    const bool march = m.estimator == Estimator::March;
    // Auto's arms (H100, docs/results/gpu.md run 17): only where the pixels leave the device
    // idle. Per-light was 1.05-1.67x faster than inline at 480x270 with 4 and 32 lights and
    // 1.2-1.8x slower at 1920x1080 (run 4). Per-step 8 was 1.30x (1000 x 100 steps) and 1.54x
    // (10000 x 100) faster than inline on the grid with one light, 1.24x than per-light with
    // four at 10000 x 100; with 10 shadow steps, fewer primary steps or a procedural field
    // (1.1-2x slower) it lost.
    const bool small = size_t(job.width) * size_t(job.height) <=
                       size_t(2048) * size_t(std::max(1, multiprocessors));
    const bool autoPerStep = asked == ShadowStrategy::Auto && small && march && lights > 0 &&
                             density.hasGrid && m.stepSize <= 0.0f && m.steps >= 1000 &&
                             m.shadowStepSize <= 0.0f && m.shadowSteps >= 100;
    const bool autoPerLight =
        asked == ShadowStrategy::Auto && small && march && lights >= 4 && !autoPerStep;
    ShadowPlan plan;
    if (asked == ShadowStrategy::PerLight || autoPerLight) {
        if (march) {
            plan.strategy = ShadowStrategy::PerLight;
            plan.lanes = perLightLanes(lights);
        } else {
            plan.fallback = "per-light is built for the march estimator only";
        }
    } else if ((asked == ShadowStrategy::PerStep && lights > 0) || autoPerStep) {
        if (march) {
            plan.strategy = ShadowStrategy::PerStep;
            plan.lanes = job.stepLanes;
        } else {
            plan.fallback = "per-step is built for the march estimator only";
        }
    } else if (asked == ShadowStrategy::Split && lights > 0) {
        if (!march) {
            plan.fallback = "split is built for the march estimator only";
        } else if (!density.hasGrid || density.hasBounds) {
            plan.fallback = "split is built for grids without a bounding mesh only";
        } else {
            plan.strategy = ShadowStrategy::Split;
            plan.lanes = job.stepLanes;
        }
    }
    return plan;
}

SceneView makeSceneView(const RenderJob& job, const Light* lights)
{
    SceneView s;
    s.camera = CameraFrame::make(job.camera, job.width, job.height);
    s.medium = job.medium;
    s.march = job.march;
    s.lights = lights;
    s.lightCount = int(job.lights.size());
    s.width = job.width;
    s.height = job.height;
    return s;
}

namespace {

constexpr int kTile = 16;

struct SampleCounts {
    uint64_t primary = 0, shadow = 0;
};

template <Attenuation A, Estimator E, class Field, class Lights>
SampleCounts renderTiles(const Field& field, const SceneView& view, const Lights& lights,
                         Image& image, const ProgressFn& progress)
{
    tbb::enumerable_thread_specific<SampleCounts> samples;
    const int tilesX = (view.width + kTile - 1) / kTile, tilesY = (view.height + kTile - 1) / kTile;
    const int totalTiles = tilesX * tilesY;
    std::atomic<int> done{0};
    std::mutex progressMutex;
    tbb::parallel_for(
        tbb::blocked_range2d<int>(0, tilesY, 1, 0, tilesX, 1),
        [&](const tbb::blocked_range2d<int>& r) {
            const auto& density = makeSampler(field);
            SampleCounts& local = samples.local();
            for (int ty = r.rows().begin(); ty < r.rows().end(); ++ty) {
                for (int tx = r.cols().begin(); tx < r.cols().end(); ++tx) {
                    const int y1 = std::min(view.height, (ty + 1) * kTile),
                              x1 = std::min(view.width, (tx + 1) * kTile);
                    for (int y = ty * kTile; y < y1; ++y)
                        for (int x = tx * kTile; x < x1; ++x) {
                            const PixelSample p = shadePixel<A, E>(density, view, x, y, lights);
                            float* out = &image.rgba[(size_t(y) * view.width + x) * 4];
                            for (int c = 0; c < 4; ++c) out[c] = p.rgba[c];
                            local.primary += p.primarySamples;
                            local.shadow += p.shadowSamples;
                        }
                    const int finished = ++done;
                    if (progress) {
                        std::unique_lock<std::mutex> lock(progressMutex, std::try_to_lock);
                        if (lock.owns_lock()) progress(double(finished) / totalTiles);
                    }
                }
            }
        });
    SampleCounts total;
    for (const SampleCounts& v : samples) total.primary += v.primary, total.shadow += v.shadow;
    return total;
}

}  // namespace

RenderStats renderCpu(const DensitySpec& density, const RenderJob& job, Image& image,
                      const ProgressFn& progress, int threads)
{
    validateJob(job);
    const int cores = int(std::max(1u, std::thread::hardware_concurrency()));
    const int used = threads > 0 ? threads : cores;
    std::unique_ptr<tbb::global_control> limit;
    if (threads > 0)
        limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                      size_t(threads));
    image.width = job.width;
    image.height = job.height;
    image.rgba.assign(size_t(job.width) * job.height * 4, 0.0f);

    const auto start = std::chrono::steady_clock::now();
    RenderStats stats;
    stats.backend = "cpu";
    stats.device = std::to_string(used) + " thread" + (used == 1 ? "" : "s");
    const SampleCounts counts = dispatchField(density, [&](const auto& field) {
        const SceneView view = makeSceneView(job, job.lights.data());
        return dispatchEstimator(job.march, [&](auto a, auto e) {
            return dispatchLights(view.lightCount, [&](auto lights) {
                return renderTiles<decltype(a)::value, decltype(e)::value>(field, view, lights,
                                                                           image, progress);
            });
        });
    });
    stats.densitySamples = counts.primary + counts.shadow;
    stats.shadowSamples = counts.shadow;
    stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (progress) progress(1.0);
    return stats;
}

void copyWithAllCores(float* dst, const float* src, size_t count)
{
    constexpr size_t kPiece = size_t(1) << 16;  // floats a task: 256 KiB
    tbb::parallel_for(
        tbb::blocked_range<size_t>(0, count, kPiece), [&](const tbb::blocked_range<size_t>& r) {
            std::memcpy(dst + r.begin(), src + r.begin(), (r.end() - r.begin()) * sizeof(float));
        });
}

}  // namespace vdbm
