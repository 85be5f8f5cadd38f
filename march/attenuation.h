// Attenuation variants: four ways to carry transmittance T along a march of fixed steps.
//
// A segment is marched with a constant step dt (begin() starts a segment; T carries over from
// the previous one, so a ray may be marched over several inside intervals); the per-step factor for
// density rho is b^rho with b = exp(-sigma_t dt), so after steps of densities rho_1..rho_n
//     T = T_0 * exp(-sigma_t * dt * sum rho_j).
// The variants compute that number differently (design.md, "Attenuation variants"):
//   incremental     T *= exp(-sigma_t rho dt) every step. T is carried as two floats
//                   (hi + lo, with the exact product and sum errors from fma, folded back into
//                   hi every step), and a factor near 1 is applied as T -= T * a with
//                   a = -expm1(-sigma_t rho dt), so the per-step rounding does not build up:
//                   plain float `T *= expf(..)` drifts by up to N * 2^-24 (2.8e-5 measured at
//                   1024 steps), this form stays within ~2e-6 to millions of steps.
//   powf            T = T_0 * powf(b, S), S = sum rho (compensated float sum). The rounding of
//                   b itself would be raised to the power S (error S * 2^-24); its residual
//                   e = log(b) + sigma_t dt is taken once per segment and folded back in.
//   pow             the same in double precision.
//   optical-depth   T = expf(-sigma_t * D), D = sum rho dt (compensated float sum).
// Every variant returns T in [0, 1], never NaN; float results below FLT_MIN are flushed to 0
// (optical depth past ~87), so CPU and GPU agree whatever their denormal mode.
#pragma once

#include "core/math.h"
#include "core/names.h"

#include <type_traits>

namespace vdbm {

enum class Attenuation : uint8_t { Incremental, Powf, Pow, OpticalDepth };

constexpr float kFloatMin = 1.17549435e-38f;

VDBM_HOSTDEV VDBM_FORCEINLINE float flushTiny(float t)
{
    return t < kFloatMin ? 0.0f : (t > 1.0f ? 1.0f : t);
}

/// Kahan-compensated float accumulator.
struct CompensatedSum {
    float sum = 0.0f, carry = 0.0f;
    VDBM_HOSTDEV VDBM_FORCEINLINE void add(float v)
    {
        const float y = v - carry;
        const float t = sum + y;
        carry = (t - sum) - y;
        sum = t;
    }
    VDBM_HOSTDEV VDBM_FORCEINLINE float value() const { return sum - carry; }
};

template <Attenuation A>
struct Transmittance;

template <>
struct Transmittance<Attenuation::Incremental> {
    Vec3 hi{1.0f}, lo{0.0f};
    Vec3 sigmaDt{0.0f};
    bool grey = false;  // equal channels: one channel is computed and copied
    VDBM_HOSTDEV void begin(Vec3 sigmaT, float dt)
    {
        sigmaDt = sigmaT * dt;
        grey = sigmaDt.x == sigmaDt.y && sigmaDt.y == sigmaDt.z && hi.x == hi.y && hi.y == hi.z &&
               lo.x == lo.y && lo.y == lo.z;
    }
    VDBM_HOSTDEV VDBM_FORCEINLINE void add(float rho)
    {
        const int channels = grey ? 1 : 3;
        for (int c = 0; c < channels; ++c) {
            const float x = sigmaDt[c] * rho;
            const float h = hi[c];
            if (x < 0.5f) {
                // factor = 1 - a near 1: subtract h * a, keeping both rounding errors.
                const float a = -expm1f(-x);
                const float d = mulRn(h, a);
                const float e1 = fmaf(h, a, -d);  // h * a = d + e1 exactly
                const float nh = h - d;
                const float e2 = (h - nh) - d;  // h - d = nh + e2 exactly (h >= d)
                renormalize(nh, (lo[c] - lo[c] * a) + (e2 - e1), hi[c], lo[c]);
            } else {
                // A small factor is exact to an ulp as it is; 1 - a would round to 0.
                const float f = expf(-x);
                const float nh = mulRn(h, f);
                renormalize(nh, fmaf(lo[c], f, fmaf(h, f, -nh)), hi[c], lo[c]);
            }
        }
        if (grey) {
            hi.y = hi.z = hi.x;
            lo.y = lo.z = lo.x;
        }
    }
    VDBM_HOSTDEV VDBM_FORCEINLINE Vec3 value() const
    {
        return {flushTiny(hi.x + lo.x), flushTiny(hi.y + lo.y), flushTiny(hi.z + lo.z)};
    }

private:
    /// h + l as hi + lo with |lo| at most half an ulp of hi (Fast2Sum, |h| >= |l|): the low
    /// part holds this step's rounding alone, never a sum of every step's, whose own rounding
    /// would grow with the step count.
    VDBM_HOSTDEV VDBM_FORCEINLINE static void renormalize(float h, float l, float& hiOut,
                                                          float& loOut)
    {
        const float s = h + l;
        loOut = l - (s - h);
        hiOut = s;
    }
};

template <>
struct Transmittance<Attenuation::Powf> {
    Vec3 t0{1.0f};        // T at the start of the segment
    Vec3 base{1.0f};      // b = exp(-sigma_t dt)
    Vec3 residual{0.0f};  // log(b) + sigma_t dt: what rounding b lost
    CompensatedSum s;
    VDBM_HOSTDEV void begin(Vec3 sigmaT, float dt)
    {
        t0 = value();
        s = CompensatedSum{};
        for (int c = 0; c < 3; ++c) {
            const float x = sigmaT[c] * dt;
            base[c] = expf(-x);
            residual[c] = base[c] > 0.0f ? logf(base[c]) + x : 0.0f;
        }
    }
    VDBM_HOSTDEV VDBM_FORCEINLINE void add(float rho) { s.add(rho); }
    VDBM_HOSTDEV VDBM_FORCEINLINE Vec3 value() const
    {
        const float sum = s.value();
        Vec3 t;
        for (int c = 0; c < 3; ++c) {
            // exp(-u) to second order where |u| is small enough for that to be exact in float
            // (the third-order term u^3 / 6 below 2e-10); u has either sign.
            const float u = sum * residual[c];
            const float corr = fabsf(u) < 1e-3f ? 1.0f - u * (1.0f - 0.5f * u) : expf(-u);
            t[c] = flushTiny(t0[c] * powf(base[c], sum) * corr);
        }
        return t;
    }
};

template <>
struct Transmittance<Attenuation::Pow> {
    double t0[3] = {1.0, 1.0, 1.0};
    double base[3] = {1.0, 1.0, 1.0};
    double s = 0.0;
    VDBM_HOSTDEV void begin(Vec3 sigmaT, float dt)
    {
        for (int c = 0; c < 3; ++c) {
            t0[c] = channel(c);
            base[c] = exp(-double(sigmaT[c]) * double(dt));
        }
        s = 0.0;
    }
    VDBM_HOSTDEV VDBM_FORCEINLINE void add(float rho) { s += double(rho); }
    VDBM_HOSTDEV VDBM_FORCEINLINE double channel(int c) const { return t0[c] * pow(base[c], s); }
    VDBM_HOSTDEV VDBM_FORCEINLINE Vec3 value() const
    {
        return {flushTiny(float(channel(0))), flushTiny(float(channel(1))),
                flushTiny(float(channel(2)))};
    }
};

template <>
struct Transmittance<Attenuation::OpticalDepth> {
    Vec3 sigmaT{0.0f};
    float dt = 0.0f;
    bool grey = false;     // one exp serves all three channels
    CompensatedSum depth;  // sum of rho * dt over all segments
    VDBM_HOSTDEV void begin(Vec3 s, float step)
    {
        sigmaT = s;
        dt = step;
        grey = s.x == s.y && s.y == s.z;
    }
    VDBM_HOSTDEV VDBM_FORCEINLINE void add(float rho) { depth.add(rho * dt); }
    VDBM_HOSTDEV VDBM_FORCEINLINE Vec3 value() const
    {
        const float d = depth.value();
        if (grey) return Vec3(flushTiny(expf(-sigmaT.x * d)));
        return {flushTiny(expf(-sigmaT.x * d)), flushTiny(expf(-sigmaT.y * d)),
                flushTiny(expf(-sigmaT.z * d))};
    }
};

/// Whether every channel of T is below `cutoff` (logInverseCutoff = -ln cutoff): optical depth
/// answers without an exp (sigma_min D > -ln cutoff), the other variants from T itself.
template <Attenuation A>
VDBM_HOSTDEV VDBM_FORCEINLINE bool transmittanceBelow(const Transmittance<A>& tr, float cutoff,
                                                      float logInverseCutoff)
{
    if constexpr (A == Attenuation::OpticalDepth)
        return minComponent(tr.sigmaT) * tr.depth.value() > logInverseCutoff;
    else
        return maxComponent(tr.value()) < cutoff;
}

/// The variants' names in scenes, flags and results.
inline constexpr EnumName<Attenuation> kAttenuationNames[] = {
    {"incremental", Attenuation::Incremental},
    {"powf", Attenuation::Powf},
    {"pow", Attenuation::Pow},
    {"optical-depth", Attenuation::OpticalDepth}};

inline const char* attenuationName(Attenuation a) { return nameIn(kAttenuationNames, a); }

/// Calls f(std::integral_constant<Attenuation, A>{}) for the runtime choice `a`.
template <class F>
decltype(auto) dispatchAttenuation(Attenuation a, F&& f)
{
    switch (a) {
        case Attenuation::Powf:
            return f(std::integral_constant<Attenuation, Attenuation::Powf>{});
        case Attenuation::Pow:
            return f(std::integral_constant<Attenuation, Attenuation::Pow>{});
        case Attenuation::OpticalDepth:
            return f(std::integral_constant<Attenuation, Attenuation::OpticalDepth>{});
        case Attenuation::Incremental:
            break;
    }
    return f(std::integral_constant<Attenuation, Attenuation::Incremental>{});
}

}  // namespace vdbm
