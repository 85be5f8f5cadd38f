// The render benchmark's scene (bench/render_bench.cpp): the data/ cloud seen from the front,
// sigma_t 14.4, lights around it, and the procedural cloud.
#pragma once

#include "march/render.h"

#include <cmath>
#include <vector>

namespace vdbm {
namespace bench {

/// n lights around the cloud: directional at even indices, point at odd ones.
inline std::vector<Light> makeLights(int n)
{
    std::vector<Light> lights;
    for (int i = 0; i < n; ++i) {
        const float a = 6.2831853f * float(i) / float(n);
        Light l;
        if (i % 2 == 0) {
            l.type = LightType::Directional;
            l.direction = normalize(Vec3(std::cos(a), 0.8f, std::sin(a)));
            l.intensity = 5.0f / float(n);
        } else {
            l.type = LightType::Point;
            l.position = Vec3(2.0f * std::cos(a), -0.5f, 2.0f * std::sin(a));
            l.intensity = 3.0f / float(n);
        }
        lights.push_back(l);
    }
    return lights;
}

/// The benchmark's procedural cloud: warped noise in an ellipsoid.
inline DensitySpec proceduralCloud()
{
    FieldLeaf n;
    n.kind = FieldKind::Noise;
    n.noise.radii = Vec3(1.4f, 0.75f, 1.0f);
    n.noise.frequency = 1.3f;
    n.noise.amplitude = 0.6f;
    n.noise.threshold = 0.35f;
    n.noise.warp = 0.35f;
    n.noise.seed = 7;
    DensitySpec spec;
    spec.leaves.push_back(n);
    return spec;
}

/// The benchmark's camera and medium (the data/ cloud seen from the front, sigma_t 14.4).
inline RenderJob benchJob(int width, int height, int lights)
{
    RenderJob job;
    job.width = width;
    job.height = height;
    job.camera.position = Vec3(0.0f, 0.3f, 4.2f);
    job.camera.lookAt = Vec3(0.0f);
    job.camera.fovDegrees = 42.0f;
    job.medium.sigmaA = Vec3(0.4f);
    job.medium.sigmaS = Vec3(14.0f);  // grey: delta tracking renders it
    job.medium.g = 0.4f;
    job.lights = makeLights(lights);
    return job;
}

}  // namespace bench
}  // namespace vdbm
