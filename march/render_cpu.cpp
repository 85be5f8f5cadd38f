// The CPU backend (TBB): the frame's set-up and the dispatch to its field's tiles.
#include "march/render_cpu_tiles.h"

#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <string>
#include <thread>

namespace vdbm {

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
    const PixelWindow window = job.region();
    image.width = window.width;
    image.height = window.height;
    image.rgba.assign(size_t(window.width) * window.height * 4, 0.0f);

    const auto start = std::chrono::steady_clock::now();
    RenderStats stats;
    stats.backend = "cpu";
    stats.device = std::to_string(used) + " thread" + (used == 1 ? "" : "s");
    const SceneView view = makeSceneView(job, job.lights.data());
    const SampleCounts counts = dispatchField(
        density, [&](const auto& field) { return renderCpuField(field, view, image, progress); });
    stats.densitySamples = counts.primary + counts.shadow;
    stats.shadowSamples = counts.shadow;
    stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (progress) progress(1.0);
    return stats;
}

}  // namespace vdbm
