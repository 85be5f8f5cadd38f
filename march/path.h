// Volumetric path tracing (docs/design.md, "Multiple scattering"): the per-sample code of the
// `path` transport, run by the CPU tiles and the CUDA kernel alike.
//
// A path starts at the camera and alternates free flights and scattering events:
//   - a free flight samples tentative collisions against the majorant (tracking.h) and, at
//     each, picks absorption, scattering or a null collision: with the probabilities
//     sigma_a rho / sigma_bar, sigma_s rho / sigma_bar and the rest for a grey medium (the
//     path's weight stays 1), by spectral tracking for a chromatic one (Kutz et al. 2017: the
//     probabilities are the weight-averaged ones, the weight takes each channel's ratio);
//   - an emitting medium adds weight * sigma_a rho / sigma_bar * L_e at each tentative
//     collision (its expectation is the integral of T sigma_a rho L_e along the flight);
//   - at a scattering event, next-event estimation adds weight * phase * E_l * T_l for every
//     light, T_l by ratio tracking; the next direction is drawn from the Henyey-Greenstein
//     phase function exactly, so it leaves the weight unchanged; Russian roulette plays on
//     the weight once its largest channel falls below 1;
//   - a flight that leaves the field sees the environment's radiance in its direction times
//     the weight. A map is also sampled at each scattering event, as a light is; the two
//     strategies are weighted by the balance heuristic (Environment::withEscapes), so that a
//     small bright sun is found by its sampled directions and a sharp phase lobe by the path.
// A path takes at most `bounces` scattering events; the flight after the last one still
// counts the environment it reaches (not the emission along it), so that lights and the
// environment are both lit through `bounces` events, emission through `bounces` - 1, whether
// or not there is an environment. Alpha is 1 - the camera flight's escape weight (an unbiased
// estimate of the primary ray's transmittance).
#pragma once

#include "march/integrator.h"

namespace vdbm {

/// How a free flight ended.
enum class Flight : uint8_t { Escaped, Scattered, Absorbed };

/// What a path carries from one event to the next.
struct PathState {
    Ray ray;
    Vec3 weight{1.0f};
    Vec3 radiance{0.0f};
};

/// One free flight along p.ray from its origin (`fromCamera`: the camera, clipped in double
/// precision; else a point inside the field). Returns how it ended; at a scattering event `t`
/// is where along the ray. Emission is added to p.radiance on the way where `emits`.
template <class Density, class Emission>
VDBM_HOSTDEV inline Flight flyFree(const Density& density, const SceneView& s, PathState& p,
                                   bool fromCamera, bool emits, HashStream& rng, float& t,
                                   uint64_t& samples, const Emission& emission)
{
    const Medium& m = s.medium;
    const Vec3 sigmaT = m.sigmaT();
    const float sigmaMax = maxComponent(sigmaT);
    const bool grey = sigmaT.x == sigmaT.y && sigmaT.y == sigmaT.z && m.sigmaS.x == m.sigmaS.y &&
                      m.sigmaS.y == m.sigmaS.z;
    const auto along = alongRay(density, p.ray);
    Flight result = Flight::Escaped;
    const auto visit = [&](float tc, float rho, float sigmaBar) {
        if (!(rho > 0.0f)) return true;  // a null collision of weight 1
        const Vec3 sa = m.sigmaA * rho, ss = m.sigmaS * rho;
        if constexpr (Emission::kAny)
            if (emits) p.radiance += p.weight * sa * (1.0f / sigmaBar) * emission(s, p.ray.at(tc));
        const float u = rng.next();
        if (grey) {
            if (u * sigmaBar < sa.x) {
                result = Flight::Absorbed;
                return false;
            }
            if (u * sigmaBar < sa.x + ss.x) {
                result = Flight::Scattered;
                t = tc;
                return false;
            }
            return true;
        }
        // Spectral tracking: the events' probabilities are their weight-averaged shares.
        const Vec3 sn = vmax(Vec3(sigmaBar) - sa - ss, Vec3(0.0f));
        const float pa = dot(p.weight, sa), ps = dot(p.weight, ss), pn = dot(p.weight, sn);
        const float sum = pa + ps + pn;
        if (!(sum > 0.0f) || u * sum < pa) {
            result = Flight::Absorbed;
            return false;
        }
        if (u * sum < pa + ps) {
            p.weight = p.weight * ss * (sum / (sigmaBar * ps));
            result = Flight::Scattered;
            t = tc;
            return false;
        }
        p.weight = p.weight * sn * (sum / (sigmaBar * pn));
        return true;
    };
    const auto flight = [&](const Interval& seg) {
        return forEachCollision(along, seg, sigmaMax, rng, samples, visit);
    };
    if (fromCamera)
        forEachSegment(density, p.ray, 0.0f, kInf, flight);
    else
        forEachShadowSegment(density, along, p.ray, kInf, flight);
    return result;
}

/// One path from the camera ray: its radiance, and in `transmittance` the camera flight's
/// escape weight (0 where it scattered or was absorbed). `key` seeds its streams.
template <class Density, class Inscatter = InlineInscatter, class Emission = NoEmission>
VDBM_HOSTDEV inline RaySample tracePath(const Density& density, const SceneView& s,
                                        const Ray& cameraRay, uint32_t key,
                                        const Inscatter& inscatter = Inscatter{},
                                        const Emission& emission = Emission{})
{
    RaySample out;
    out.transmittance = Vec3(0.0f);
    PathState p;
    p.ray = cameraRay;
    const bool lit = Inscatter::kAny && s.sources() > 0;
    const bool sky = s.environment.any();
    HashStream rng{hashCombine(key, 0x706174u)};
    float phase = 1.0f;  // the density the flight's direction was drawn with (not the camera's)
    for (int events = 0;; ++events) {
        float t = 0.0f;
        // The flight after the last event allowed only reaches the sky: emission seen along it
        // would have scattered `bounces` times before, past what lights are seen through.
        const Flight f = flyFree(density, s, p, events == 0, events < s.march.bounces, rng, t,
                                 out.primarySamples, emission);
        if (f == Flight::Escaped) {
            if (events == 0) out.transmittance = p.weight;
            if (sky) {
                const float w =
                    events > 0 && lit ? s.environment.escapeWeight(p.ray.dir, phase) : 1.0f;
                p.radiance += p.weight * s.environment.radiance(p.ray.dir) * w;
            }
            break;
        }
        // A scattering past the last one allowed ends the path, as does absorption.
        if (f == Flight::Absorbed || events >= s.march.bounces) break;
        const Vec3 x = p.ray.at(t);
        if (lit)
            p.radiance += p.weight *
                          inscatter.template operator()<Attenuation::Incremental, Estimator::Ratio>(
                              density, s, x, p.ray.dir, hashCombine(key, uint32_t(events) + 1u),
                              out.shadowSamples);
        if (events + 1 >= s.march.bounces && !sky) break;  // nothing left to reach
        const float q = maxComponent(p.weight);
        if (q < 1.0f) {
            if (!(rng.next() < q)) break;
            p.weight = p.weight * (1.0f / q);
        }
        const float u0 = rng.next(), u1 = rng.next();
        const Vec3 next = sampleHG(p.ray.dir, s.medium.g, u0, u1);
        if (s.environment.withEscapes) phase = phaseHG(dot(next, p.ray.dir), s.medium.g);
        p.ray = Ray{x, next};
    }
    out.radiance = p.radiance;
    return out;
}

}  // namespace vdbm
