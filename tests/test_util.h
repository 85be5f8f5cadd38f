// Helpers shared by the tests: march a bare transmittance ray through any field.
#pragma once

#include "march/integrator.h"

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

inline Vec3 randomUnit(std::mt19937& rng)
{
    std::normal_distribution<float> n;
    for (;;) {
        const Vec3 v{n(rng), n(rng), n(rng)};
        if (length(v) > 1e-3f) return normalize(v);
    }
}

}  // namespace vdbm::test
