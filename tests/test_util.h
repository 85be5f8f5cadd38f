// Helpers shared by the tests: march a bare transmittance ray through any field.
#pragma once

#include "march/integrator.h"
#include "march/render.h"

#include <random>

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

template <class Field>
Vec3 transmittance(const Field& field, const SceneView& s, const Ray& ray, Attenuation a)
{
    return dispatchAttenuation(a, [&](auto tag) {
        return marchRay<decltype(tag)::value>(field, s, ray, 1u).transmittance;
    });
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

inline Vec3 randomUnit(std::mt19937& rng)
{
    std::normal_distribution<float> n;
    for (;;) {
        const Vec3 v{n(rng), n(rng), n(rng)};
        if (length(v) > 1e-3f) return normalize(v);
    }
}

}  // namespace vdbm::test
