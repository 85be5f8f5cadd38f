// What a render will cost, estimated before it starts, and the limits on it.
#pragma once

#include "march/render.h"

#include <cstdint>
#include <string>
#include <vector>

namespace vdbm {

/// A bound on a job's cost, known before it runs: the frame's bytes and its density samples.
/// Each ray crosses the density's bounding box along its diagonal in the estimator's steps
/// (march: `steps`, or the diagonal over the step length; adaptive: the box's largest optical
/// depth over the step depth; ratio and delta: that depth, the expected tentative collisions),
/// and every step is lit, marching each light's shadow ray by the same rule. Skipping, cutoffs
/// and roulette only lower the count.
struct WorkEstimate {
    uint64_t frameBytes = 0;  ///< the RGBA float frame
    double samplesPerRay = 0.0;
    double shadowSamplesPerStep = 0.0;  ///< every light's shadow ray from one lit step
    double samples = 0.0;               ///< per frame: pixels x spp x per ray x (1 + shadow)
    /// On a CUDA device: the grids' uploads (density/grid.h deviceBytes), the environment map,
    /// and the frame.
    uint64_t deviceGridBytes = 0, deviceBytes = 0;
};
WorkEstimate estimateWork(const DensitySpec& density, const RenderJob& job);

/// Beyond these a render is refused unless forced: hours even on a GPU, or a frame most hosts
/// cannot hold.
constexpr double kMaxSamples = 1e13;
constexpr uint64_t kMaxFrameBytes = uint64_t(8) << 30;
/// Beyond these it runs with a warning: minutes or more on a CPU, or a frame of gigabytes.
constexpr double kLargeSamples = 1e10;
constexpr uint64_t kLargeFrameBytes = uint64_t(1) << 30;

/// Throws std::invalid_argument, stating the estimate, where it passes a limit and `force` is
/// not set; returns the warnings for what is large.
std::vector<std::string> checkWork(const WorkEstimate& work, const RenderJob& job, bool force);

/// Why the work does not fit a CUDA device with `freeBytes` free (stating both), empty where
/// it fits.
std::string deviceMemoryShortfall(const WorkEstimate& work, uint64_t freeBytes);

}  // namespace vdbm
