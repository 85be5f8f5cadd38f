// `--transport auto`: which light transport a scene needs, decided from what it holds (its
// optical thickness seen from the camera and its albedo), before the render.
#pragma once

#include "march/render.h"

#include <string>

namespace vdbm {

/// The transport chosen for a job, with what it was chosen from.
struct TransportPlan {
    Transport transport = Transport::Single;
    int bounces = 1;
    Octaves octaves;
    double depth = 0.0;   ///< the largest optical depth of the probe rays (capped at 50)
    double albedo = 0.0;  ///< the medium's largest channel of albedo
    double reach = 0.0;   ///< albedo * (1 - exp(-depth / 2)): how much light scatters again
    std::string why;      ///< one line for the progress output and the stats
};

/// Marches 5 x 5 camera rays across the image (256 steps, no lights) for the optical depth,
/// then picks, by the share of scattered light that scatters again, `reach`:
///   reach < 0.1        single: multiple scattering adds under about a tenth
///   reach < 0.5        octaves (4): a moderate share, approximated
///   else               path, with as many bounces as carry 1e-3 of the light (albedo^n)
TransportPlan planTransport(const DensitySpec& density, const RenderJob& job);

}  // namespace vdbm
