// Majorant-driven estimators (design.md, "Estimators"): ratio and delta tracking, unbiased, and
// the adaptive step of the fixed-step march. All of them walk a ray through the spans of its
// density's majorant (density/majorant.h, MajorantIterator: a grid's majorant cells, or one
// bound for procedural fields).
//
// Tracking samples tentative collisions of a Poisson process whose rate is the majorant
// sigma_bar(t) = max_c sigma_t,c * rho_bar(t) (free flights -ln(1 - u) / sigma_bar, restarted at
// each span's end: the process is memoryless). At a tentative collision with density rho:
//   ratio  T_c *= 1 - sigma_t,c rho / sigma_bar   (E[prod] = exp(-int sigma_t,c rho), any rho)
//   delta  the collision is real with probability sigma_t rho / sigma_bar: T = 0, stop
// In-scattering on the primary ray: ratio tracking adds T * sigma_s rho / sigma_bar * L_in at
// every tentative collision (its expectation is int T sigma_s rho L_in dt, as the march's sum);
// delta tracking takes albedo * L_in at the real collision. Ratio weights below kRouletteBelow
// are played by Russian roulette (survivors divided by their odds), which keeps the mean.
#pragma once

#include "core/math.h"
#include "density/majorant.h"
#include "march/attenuation.h"
#include "march/scene.h"

namespace vdbm {

/// A counter-based stream of uniform numbers in [0, 1): the same on every backend.
struct HashStream {
    uint32_t key = 0;
    uint32_t n = 0;
    VDBM_HOSTDEV VDBM_FORCEINLINE float next() { return hashToUnit(hashCombine(key, n++)); }
};

/// Ratio-tracking weights below this are played by Russian roulette.
constexpr float kRouletteBelow = 0.05f;

/// Russian roulette on a ratio-tracking weight: returns false when the ray stops (T = 0).
VDBM_HOSTDEV inline bool rouletteSurvives(Vec3& T, HashStream& rng)
{
    const float m = maxComponent(T);
    if (m >= kRouletteBelow) return true;
    const float p = m / kRouletteBelow;
    if (!(m > 0.0f) || rng.next() >= p) {
        T = Vec3(0.0f);
        return false;
    }
    T = T * (1.0f / p);
    return true;
}

/// Calls f(s0, s1, bound) for each span [s0, s1) of `seg` over which the majorant is `bound`,
/// in order, until f returns false; returns false then. Positions are relative to seg.t0, so
/// the segment keeps its exact length far from the origin.
template <class RaySampler, class F>
VDBM_HOSTDEV inline bool forEachMajorantSpan(const RaySampler& along, const Interval& seg, F&& f)
{
    MajorantIterator spans = along.majorants(seg.t0);
    float s = 0.0f;
    for (;;) {
        const float end = minf(seg.length, spans.exit() - seg.t0);
        if (!f(s, end, spans.bound())) return false;
        if (!(end < seg.length)) return true;
        s = maxf(s, end);
        spans.advance();
    }
}

/// Calls visit(t, rho, sigmaBar) at each tentative collision along `seg` (the Poisson process of
/// rate sigmaMax * the majorant), in order, until visit returns false; returns false then. A
/// flight that overshoots its span restarts at the span's end (memoryless); spans whose bound
/// is 0 are crossed without a sample.
template <class RaySampler, class F>
VDBM_HOSTDEV inline bool forEachCollision(const RaySampler& along, const Interval& seg,
                                          float sigmaMax, HashStream& rng, uint64_t& samples,
                                          F&& visit)
{
    return forEachMajorantSpan(along, seg, [&](float s, float end, float bound) {
        const float rate = sigmaMax * bound;
        if (!(rate > 0.0f)) return true;
        for (;;) {
            s += -logf(1.0f - rng.next()) / rate;
            if (!(s < end)) return true;
            const float t = seg.t0 + s;
            ++samples;
            if (!visit(t, maxf(along(t), 0.0f), rate)) return false;
        }
    });
}

/// The spans of the adaptive march along `seg`: calls march(t0, length, n) for each span of the
/// majorant whose bound is above minDensity, with n steps whose optical depth bound, weighted by
/// the transmittance at the span's start (weight(): the largest channel), is at most stepDepth:
/// sigmaMax * bound * length * T / n <= stepDepth. A step's error in T is at most about T times
/// its optical depth, so this bounds each step's error; where T is small, strides are long.
/// Spans at or below minDensity take no step. Stops when march returns false; returns false
/// then.
template <class RaySampler, class W, class F>
VDBM_HOSTDEV inline bool forEachAdaptiveSpan(const RaySampler& along, const Interval& seg,
                                             float sigmaMax, float stepDepth, float minDensity,
                                             W&& weight, F&& march)
{
    return forEachMajorantSpan(along, seg, [&](float s, float end, float bound) {
        if (!(bound > minDensity && end > s)) return true;
        const float n = ceilf(sigmaMax * bound * (end - s) * weight() / stepDepth);
        return march(seg.t0 + s, end - s, n < 1.0f ? 1 : (n > 1e6f ? 1000000 : int(n)));
    });
}

/// Delta tracking: whether a tentative collision is a real one (probability sigma / sigmaBar).
VDBM_HOSTDEV inline bool realCollision(HashStream& rng, float sigma, float sigmaBar)
{
    return rng.next() * sigmaBar < sigma;
}

/// Ratio tracking: T times the null-collision weight 1 - sigma_t rho / sigmaBar per channel,
/// then Russian roulette; false when the ray stops.
VDBM_HOSTDEV inline bool ratioStep(Vec3& T, Vec3 sigmaT, float rho, float sigmaBar, HashStream& rng)
{
    T = T * (Vec3(1.0f) - sigmaT * (rho / sigmaBar));
    return rouletteSurvives(T, rng);
}

}  // namespace vdbm
