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
};

/// RGBA float framebuffer, rows top to bottom.
struct Image {
    int width = 0, height = 0;
    std::vector<float> rgba;
};

struct RenderStats {
    std::string backend;
    std::string device;
    uint64_t densitySamples = 0;
    double seconds = 0.0;
};

/// Called with the finished fraction in [0, 1]; from one thread at a time.
using ProgressFn = std::function<void(double)>;

/// Throws std::invalid_argument when the job cannot be rendered (size, steps, spp, lights).
void validateJob(const RenderJob& job);

/// The flat view the integrator reads; `lights` must outlive it.
SceneView makeSceneView(const RenderJob& job, const Light* lights);

/// Renders on the CPU with `threads` TBB threads (0: all cores).
RenderStats renderCpu(const DensitySpec& density, const RenderJob& job, Image& image,
                      const ProgressFn& progress = {}, int threads = 0);

}  // namespace vdbm
