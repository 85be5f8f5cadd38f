// A pixel's colour from its samples, on every backend, and the dispatch from a scene's settings
// to the integrator's specializations (estimator, attenuation, lights, emission).
#pragma once

#include "march/integrator.h"
#include "march/path.h"

#include <type_traits>

namespace vdbm {

/// One primary ray with the estimator E (Path: one path, path.h). Past the medium the ray sees
/// the environment through its transmittance (a path counts it where it escapes).
template <Attenuation A, Estimator E, class Density, class Inscatter, class Emission>
VDBM_HOSTDEV VDBM_FORCEINLINE RaySample traceRay(const Density& density, const SceneView& s,
                                                 const Ray& ray, uint32_t key,
                                                 const Inscatter& inscatter,
                                                 const Emission& emission)
{
    if constexpr (E == Estimator::Path) {
        return tracePath(density, s, ray, key, inscatter, emission);
    } else {
        RaySample r;
        if constexpr (isTracking(E))
            r = trackRay<A, E>(density, s, ray, key, inscatter, emission);
        else
            r = marchRay<A, E>(density, s, ray, key, inscatter, emission);
        if (s.environment.any()) r.radiance += r.transmittance * s.environment.radiance(ray.dir);
        return r;
    }
}

/// Key of the hash sequence for pixel (x, y), sample `sample`: the same on every backend.
VDBM_HOSTDEV VDBM_FORCEINLINE uint32_t pixelKey(int x, int y, int sample, uint32_t seed)
{
    return hashCombine(hashCombine(hashCombine(seed, uint32_t(x)), uint32_t(y)), uint32_t(sample));
}

struct PixelSample {
    float rgba[4] = {0, 0, 0, 0};
    uint64_t primarySamples = 0, shadowSamples = 0;
};

/// The colour of one pixel: RGBA with alpha = 1 - mean transmittance, averaged over spp samples
/// (pixel centre for one sample, hashed sub-pixel positions for more); samples firstSample,
/// firstSample + 1, ... of the pixel's sequence, so that passes of a progressive render add up
/// to one render of all their samples.
template <Attenuation A, Estimator E = Estimator::March, class Density,
          class Inscatter = InlineInscatter, class Emission = NoEmission>
VDBM_HOSTDEV inline PixelSample shadePixel(const Density& density, const SceneView& s, int x, int y,
                                           const Inscatter& inscatter = Inscatter{},
                                           const Emission& emission = Emission{})
{
    PixelSample out;
    Vec3 sumL{0.0f}, sumT{0.0f};
    const int spp = s.march.spp > 0 ? s.march.spp : 1;
    const bool spread = (s.march.pixelSamples > 0 ? s.march.pixelSamples : spp) > 1;
    for (int k = 0; k < spp; ++k) {
        const uint32_t key = pixelKey(x, y, s.march.firstSample + k, s.march.seed);
        float ox = 0.5f, oy = 0.5f;
        if (spread) {
            ox = hashToUnit(hashCombine(key, 0x51u));
            oy = hashToUnit(hashCombine(key, 0xa7u));
        }
        const RaySample r = traceRay<A, E>(
            density, s, s.camera.ray(float(x) + ox, float(y) + oy, s.width, s.height), key,
            inscatter, emission);
        sumL += r.radiance;
        sumT += r.transmittance;
        out.primarySamples += r.primarySamples;
        out.shadowSamples += r.shadowSamples;
    }
    const float inv = 1.0f / float(spp);
    out.rgba[0] = sumL.x * inv;
    out.rgba[1] = sumL.y * inv;
    out.rgba[2] = sumL.z * inv;
    out.rgba[3] = 1.0f - (sumT.x + sumT.y + sumT.z) * inv / 3.0f;
    return out;
}

/// Calls f(attenuation tag, estimator tag) for the settings' choice (the path transport:
/// Estimator::Path). Tracking estimators and the path tracer do no attenuation arithmetic: they
/// take one instantiation (the incremental tag, unused).
template <class F>
decltype(auto) dispatchEstimator(const MarchSettings& m, F&& f)
{
    using Tag = std::integral_constant<Attenuation, Attenuation::Incremental>;
    if (m.transport == Transport::Path)
        return f(Tag{}, std::integral_constant<Estimator, Estimator::Path>{});
    switch (m.estimator) {
        case Estimator::Ratio:
            return f(Tag{}, std::integral_constant<Estimator, Estimator::Ratio>{});
        case Estimator::Delta:
            return f(Tag{}, std::integral_constant<Estimator, Estimator::Delta>{});
        case Estimator::Adaptive:
            return dispatchAttenuation(m.attenuation, [&](auto a) {
                return f(a, std::integral_constant<Estimator, Estimator::Adaptive>{});
            });
        case Estimator::March:
        case Estimator::Path:
            break;
    }
    return dispatchAttenuation(m.attenuation, [&](auto a) {
        return f(a, std::integral_constant<Estimator, Estimator::March>{});
    });
}

/// Calls f(MediumEmission{}) when the medium emits, else f(NoEmission{}).
template <class F>
decltype(auto) dispatchEmission(const Medium& m, F&& f)
{
    if (m.emits()) return f(MediumEmission{});
    return f(NoEmission{});
}

/// Calls f(InlineInscatter{}) when the scene has sources of in-scattered light (lights or
/// environment directions, SceneView::sources), else f(NoInscatter{}).
template <class F>
decltype(auto) dispatchInscatter(int sources, F&& f)
{
    if (sources > 0) return f(InlineInscatter{});
    return f(NoInscatter{});
}

}  // namespace vdbm
