// The EXR layers beside RGBA (`--aov`) and the EXR header's description of the render. Each
// layer is a render of the same frame with the scene changed (the backend's own, the same
// pixel keys, so each layer's samples are the beauty's), except depth (march/depth.h):
//   T         T.R, T.G, T.B: transmittance per channel, the camera ray's alone (alpha is
//             1 - their mean; a path-traced frame's T is ratio-tracked)
//   depth     depth.Z (where alpha passes 0.5) and depth.mean (march/depth.h)
//   lights    light.<name>.R/G/B for each light, environment.R/G/B and emission.R/G/B where
//             the scene has them: they sum to RGB
//   direct    direct.R/G/B: light scattered once (paths of one bounce), and
//   indirect  indirect.R/G/B: the rest, RGB - direct (the path transport of 2+ bounces only)
//   albedo    albedo.R/G/B: the medium's single-scattering albedo times each channel's opacity,
//             a denoiser's guide
#pragma once

#include "cli/image_io.h"
#include "cli/scene.h"
#include "march/render.h"

#include <functional>
#include <string>
#include <vector>

namespace vdbm {

/// "T,depth,lights,direct,indirect,albedo" in any order and subset, or "all". Throws
/// std::invalid_argument naming --aov and the layers it knows.
LayerRequest parseLayers(const std::string& list);

/// Refuses, naming the layer, what the job cannot give: direct and indirect exist for paths of
/// two or more bounces (an "all" request drops them instead).
void checkLayers(LayerRequest& request, const RenderJob& job);

using LayerRenderFn = std::function<RenderStats(const RenderJob&, Image&)>;

/// The channels `request` names for the scene whose beauty is `beauty`, rendered by `render`
/// (the beauty's backend); `threads` for the depth on the CPU. Says each layer on stderr
/// unless quiet; `seconds` gets their render time.
std::vector<ExrChannel> renderLayers(const LayerRequest& request, const Scene& scene,
                                     const Image& beauty, const LayerRenderFn& render, int threads,
                                     bool quiet, double& seconds);

/// The EXR header's attributes for a render: worldToCamera and worldToNDC (camera space: x
/// right, y up, looking down -z; NDC: x and y in [-1, 1] over the frame; perspective z is
/// 1 / depth) and the settings as strings ("vdbmarch/transport", ...).
ExrMetadata renderMetadata(const Scene& scene, const RenderStats& stats);

}  // namespace vdbm
