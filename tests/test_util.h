// Helpers shared by the tests: march a bare transmittance ray through any field, the closed-form
// slab, an image channel's mean and its standard error.
#pragma once

#include "march/integrator.h"
#include "march/render.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

namespace vdbm::test {

inline constexpr Attenuation kAllVariants[] = {Attenuation::Incremental, Attenuation::Powf,
                                               Attenuation::Pow, Attenuation::OpticalDepth};

/// A scene view with no lights: marchRay then computes only transmittance.
inline SceneView transmittanceView(int steps, Vec3 sigmaT = Vec3(1.0f))
{
    SceneView s;
    s.medium.sigmaA = Vec3(0.0f);
    s.medium.sigmaS = sigmaT;
    s.march.steps = steps;
    return s;
}

/// A density of one constant sphere (density 1 unless given).
inline DensitySpec constantSphere(Vec3 center, float radius, float density = 1.0f)
{
    DensitySpec spec;
    FieldLeaf leaf;
    leaf.kind = FieldKind::ConstantSphere;
    leaf.sphere = ConstantSphere{center, radius, density};
    spec.leaves.push_back(leaf);
    return spec;
}

template <class Field>
Vec3 transmittance(const Field& field, const SceneView& s, const Ray& ray, Attenuation a)
{
    return dispatchAttenuation(a, [&](auto tag) {
        return marchRay<decltype(tag)::value>(field, s, ray, 1u).transmittance;
    });
}

/// The image's mean in channel c (less the reference's, where one is given: a z-test of an
/// unbiased image against a nearly noise-free reference) and the standard error of that mean
/// over its pixels.
struct ChannelMean {
    double mean = 0.0, stderr_ = 0.0;
};
inline ChannelMean channelMean(const Image& image, int c, const Image* reference = nullptr)
{
    const size_t n = size_t(image.width) * size_t(image.height);
    double sum = 0.0, sum2 = 0.0;
    for (size_t p = 0; p < n; ++p) {
        const double v =
            double(image.rgba[p * 4 + c]) - (reference ? reference->rgba[p * 4 + c] : 0.0);
        sum += v;
        sum2 += v * v;
    }
    ChannelMean m;
    m.mean = sum / double(n);
    m.stderr_ = std::sqrt(std::max(0.0, sum2 / double(n) - m.mean * m.mean) / double(n));
    return m;
}

/// The single-scattering slab view of design.md's closed form: an orthographic camera looking
/// down -z at a slab below z = 0, a directional light of irradiance E behind the camera, an
/// isotropic medium of extinction sigmaT and the given albedo. width x height pixels.
inline RenderJob slabJob(float sigmaT, float albedo, float E, int width, int height)
{
    RenderJob job;
    job.width = width;
    job.height = height;
    job.camera.projection = Projection::Orthographic;
    job.camera.position = Vec3(0, 0, 10);
    job.camera.lookAt = Vec3(0, 0, 0);
    job.camera.frameWidth = 1.0f;
    job.medium.sigmaS = Vec3(albedo * sigmaT);
    job.medium.sigmaA = Vec3((1.0f - albedo) * sigmaT);
    job.lights.push_back(Light{LightType::Directional, Vec3(0, 0, 1), Vec3(), Vec3(1.0f), E});
    return job;
}

/// A noise cloud of radius 1.2 at the origin: a field with empty regions and sharp edges.
inline DensitySpec noiseCloud()
{
    DensitySpec spec;
    FieldLeaf noise;
    noise.kind = FieldKind::Noise;
    noise.noise.radii = Vec3(1.2f);
    noise.noise.threshold = 0.2f;
    spec.leaves.push_back(noise);
    return spec;
}

/// Rays grazing the box [-1, 1]^3 and the unit sphere at the origin (tests of the extremes, on
/// the CPU and on the device); the fifth leaves from a corner: a zero-length segment.
inline std::vector<Ray> grazingRays()
{
    return {
        {Vec3(-5.0f, 1.0f, 0.0f), Vec3(1.0f, 0.0f, 0.0f)},               // along the top face
        {Vec3(-5.0f, 1.0f, 1.0f), Vec3(1.0f, 0.0f, 0.0f)},               // along an edge
        {Vec3(-5.0f, -5.0f, -5.0f), normalize(Vec3(1.0f))},              // through two corners
        {Vec3(-5.0f, 1.0f, 1.0f), normalize(Vec3(1.0f, 0.0f, -1e-7f))},  // tangent, almost
        {Vec3(1.0f, 1.0f, 1.0f), Vec3(1.0f, 0.0f, 0.0f)},                // leaving from a corner
        {Vec3(0.0f, 1.0f, -5.0f), Vec3(0.0f, 0.0f, 1.0f)},               // tangent to the sphere
    };
}

/// Eight rays from about 300 units beyond `center` toward it (a sphere of radius 100 there).
inline std::vector<Ray> raysToward(Vec3 center)
{
    std::vector<Ray> rays;
    for (int k = 0; k < 8; ++k)
        rays.push_back(
            {center + Vec3(3.0f * k, 20.0f, 300.0f), normalize(Vec3(-0.01f * k, -0.05f, -1.0f))});
    return rays;
}

inline Vec3 randomUnit(std::mt19937& rng)
{
    std::normal_distribution<float> n;
    for (;;) {
        const Vec3 v{n(rng), n(rng), n(rng)};
        if (length(v) > 1e-3f) return normalize(v);
    }
}

}  // namespace vdbm::test
