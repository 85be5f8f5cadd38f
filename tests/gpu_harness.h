#pragma once

#include "march/integrator.h"

#include <vector>

namespace vdbm::test {

/// Transmittance (red channel) of each ray through `field`, marched on the CUDA device.
std::vector<float> deviceTransmittance(const FieldLeaf& field, const SceneView& view,
                                       const std::vector<Ray>& rays, Attenuation a);

}  // namespace vdbm::test
