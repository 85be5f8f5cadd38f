// Rendering a scene on a backend. The CPU backend is a tbb::parallel_for over image tiles that
// calls the same per-pixel function (integrator.h) as the CUDA kernel.
#pragma once

#include "density/field.h"
#include "march/integrator.h"

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace vdbm {

/// A render request, on the host.
struct RenderJob {
    Camera camera;
    Medium medium;
    std::vector<Light> lights;
    MarchSettings march;
    int width = 640, height = 360;
    /// CUDA: specialize the kernel by what the scene holds (field kind, lights or none). Off
    /// only to measure what specialization buys: one generic kernel for every scene.
    bool specializeKernels = true;
    /// CUDA, `per-step` and `split` shadow strategies: lanes per pixel, 4 or 8; per-step: whether
    /// they share the primary ray's reads (off only to measure what sharing buys).
    int stepLanes = 8;
    bool stepSharedReads = true;
};

/// RGBA float framebuffer, rows top to bottom.
struct Image {
    int width = 0, height = 0;
    std::vector<float> rgba;
};

struct RenderStats {
    std::string backend;
    std::string device;
    uint64_t densitySamples = 0;  ///< primary + shadow
    uint64_t shadowSamples = 0;
    double seconds = 0.0;       ///< rendering (CUDA: kernels and the copy back)
    double setupSeconds = 0.0;  ///< CUDA: device allocation and upload
    double kernelSeconds = 0.0; ///< CUDA: the kernels alone (events around them)
    double launchSeconds = 0.0; ///< CUDA: the host's time issuing the launches
    double copySeconds = 0.0;   ///< CUDA: the frame's copy back, after the kernels ended
    // CUDA: what the compiler and the occupancy calculator say of the kernel that ran.
    int registers = 0;        ///< registers per thread
    int localBytes = 0;       ///< local memory (spills) per thread
    double occupancy = 0.0;   ///< resident warps per SM / the SM's maximum
};

/// Called with the finished fraction in [0, 1]; from one thread at a time.
using ProgressFn = std::function<void(double)>;

/// Throws std::invalid_argument when the job cannot be rendered (size, steps, spp, lights).
void validateJob(const RenderJob& job);

/// The flat view the integrator reads; `lights` must outlive it.
SceneView makeSceneView(const RenderJob& job, const Light* lights);

/// How the CUDA backend spreads a pixel's shadow rays: `inline`, one thread marches the primary
/// ray and every light's shadow rays; `per-light`, a group of lanes of a warp walks the same
/// primary ray and each lane marches the shadow rays of its own lights, a warp shuffle adding
/// their contributions per step; `auto`, per-step or per-light for images with fewer pixels
/// than the device holds threads, as planShadows says, else inline; `per-step`, a group of
/// RenderJob::stepLanes lanes walks the same primary ray and deals its lit steps out among
/// them, lane k taking the steps k, k + G, ..., so that G steps' shadow rays (toward every
/// light) march at once, and the lanes' radiance is added at the ray's end; `split`, the
/// RenderJob::stepLanes lanes of a group march consecutive parts of the pixel's primary ray,
/// cut by a first pass where its lit samples' work is shared evenly (integrator.h, planSplit),
/// each from the transmittance before its part, and add their parts at the ray's end.
/// Per-light and per-step are built for the march estimator, split for the march estimator
/// on a grid without a bounding mesh; the others run inline.
enum class ShadowStrategy : uint8_t { Inline, PerLight, PerStep, Split, Auto };

/// The strategy's name as the command line spells it (`per-light`, ...).
const char* strategyName(ShadowStrategy strategy);

/// Lanes per pixel for the per-light strategy: the smallest of 2, 4, 8, 32 that holds every
/// light (1 for one light or none).
inline int perLightLanes(int lights)
{
    if (lights <= 1) return 1;
    if (lights <= 2) return 2;
    if (lights <= 4) return 4;
    if (lights <= 8) return 8;
    return 32;
}

/// What the CUDA backend runs for a job and the strategy asked for: `strategy` as it resolves
/// (auto to per-step, per-light or inline; per-light, per-step or split to inline for the other
/// estimators, split also for other fields, and per-step and split to inline without lights),
/// `lanes` per pixel (the kernel's group size G: 1 inline, perLightLanes for per-light,
/// RenderJob::stepLanes for per-step and split) and, where
/// a strategy asked for by name could not run, `fallback` saying why. Decided here once, for
/// renderCuda and for the benchmark's predictions of its time.
struct ShadowPlan {
    ShadowStrategy strategy = ShadowStrategy::Inline;
    int lanes = 1;
    const char* fallback = nullptr;
};
/// Auto, from the H100 numbers of docs/results/gpu.md (run 17), where the pixels alone would
/// leave the device idle (no more than 2048 per SM of `multiprocessors`) and the march
/// estimator runs: per-step (RenderJob::stepLanes) for a grid with at least 1000 primary and 100
/// shadow steps (1.30-1.54x faster than inline with one light, 1.0-1.24x than per-light with
/// four), else per-light with 4 or more lights, else inline.
ShadowPlan planShadows(const DensitySpec& density, const RenderJob& job, ShadowStrategy asked,
                       int multiprocessors);

/// Whether a CUDA device can be used, its name, or why not. Never throws.
struct CudaDevice {
    bool available = false;
    std::string name;    ///< e.g. "NVIDIA H100 80GB HBM3"
    std::string reason;  ///< why not, when unavailable
    int multiprocessors = 0;
};
CudaDevice probeCuda();

/// Device-to-device copy bandwidth of the first CUDA device in GB/s (bytes read + written over
/// time), measured with a 1 GiB buffer; 0 when no device is available.
double measureCudaBandwidth();

/// Copies `count` floats from `src` to `dst` with every core (TBB): the CUDA backend's step from
/// its page-locked stage into an Image.
void copyWithAllCores(float* dst, const float* src, size_t count);

/// One warp of a CUDA render, timed on the device (renderCuda's `warps`): the benchmark's
/// warp table reads where a frame's kernel time goes (how full the SMs are, how long the last
/// warps run) from these rather than from a model.
struct WarpTime {
    uint64_t startNs = 0, endNs = 0;  ///< the device's global timer at the warp's start and end
    uint64_t cycles = 0;              ///< its SM's clock cycles from start to end
    uint64_t samples = 0;             ///< density samples its lanes took (primary + shadow)
    uint32_t busiestLane = 0;         ///< the most samples one lane took
    uint32_t sm = 0;                  ///< the SM it ran on
};

/// Renders on the first CUDA device; throws std::runtime_error naming the CUDA call and the
/// error when anything fails (no device, out of memory, a failed launch). With `warps`, every
/// warp of the kernels is timed into it, in launch order (a global timer read and a store at
/// each warp's start and end: for measuring, not for renders).
RenderStats renderCuda(const DensitySpec& density, const RenderJob& job, Image& image,
                       ShadowStrategy strategy = ShadowStrategy::Auto,
                       const ProgressFn& progress = {}, std::vector<WarpTime>* warps = nullptr);

/// Renders on the CPU with `threads` TBB threads (0: all cores).
RenderStats renderCpu(const DensitySpec& density, const RenderJob& job, Image& image,
                      const ProgressFn& progress = {}, int threads = 0);

}  // namespace vdbm
