// The depth layers of a frame (`--aov depth`), on the CPU. Along the ray through each pixel's
// centre, marched with the march estimator's segments and fixed steps (midpoints, no jitter):
// - z: the camera-space depth (along the camera's forward axis) where the alpha the march
//   accumulates, 1 - the mean of T's channels, passes 0.5, placed within its step by the
//   step's own exponential; +inf where alpha stays below 0.5;
// - mean: the mean camera-space depth weighted by what each step takes from that mean T, the
//   depth the medium's alpha comes from on average; +inf where the ray meets no medium.
#pragma once

#include "march/render.h"

#include <vector>

namespace vdbm {

struct DepthLayers {
    int width = 0, height = 0;   ///< the job's region
    std::vector<float> z, mean;  ///< rows top to bottom
};

/// The depth layers of job's region; `threads` as renderCpu's.
DepthLayers renderDepthCpu(const DensitySpec& density, const RenderJob& job, int threads = 0);

}  // namespace vdbm
