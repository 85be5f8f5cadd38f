// The single-scattering ray-march integrator (design.md, "The physics"): written once, run by
// the TBB loop on the CPU and by the CUDA kernel on the GPU.
//
// Primary ray over its segment [t0, t1] (the ray clipped to the field's bounds), N steps of
// length dt, samples at t0 + (i + u) dt (u = 0.5, or a hashed per-ray offset with jitter):
//     L += T_i * (1 - exp(-sigma_t rho_i dt)) * albedo * sum_l phase_l * E_l * Tshadow_l(x_i)
// where T_i is the transmittance from the camera to the start of step i. Alpha = 1 - T.
// An emitting medium adds its absorbed share of each step (docs/design.md, "Emission"):
//     L += T_i * (1 - exp(-sigma_t rho_i dt)) * (1 - albedo) * L_e(x_i)
// The environment (environment.h) is one more source of E_l: each lit step draws
// Environment::samples directions, each of weight 1 / samples; and the ray sees it past its end,
// L += T L_env(ray direction) (traceRay, pixel.h).
#pragma once

#include "core/blackbody.h"
#include "density/field.h"
#include "march/attenuation.h"
#include "march/environment.h"
#include "march/scene.h"
#include "march/tracking.h"

#include <type_traits>

namespace vdbm {

/// Where an emitting medium's radiance varies: L_e(x) = Medium::emission * emitter(x), with
/// emitter(x) by its map (EmissionMap): 1, the field f(x), or the blackbody radiance at the
/// temperature offset + scale * f(x) relative to the hottest's, looked up in a table
/// (core/blackbody.h, blackbodyTable) that reaches to the field's hottest temperature and
/// holds there. f is a grid (sampled trilinearly in its own index space) where `grid` is set,
/// else the procedural `field`. The pointers are to host or device memory, as the backend
/// renders.
struct Emitter {
    EmissionMap map = EmissionMap::Uniform;
    const FieldLeaf* field = nullptr;
    const GridField* grid = nullptr;
    float scale = 1.0f, offset = 0.0f;
    const BlackbodyEntry* blackbody = nullptr;  ///< at 0, hottest / (entries - 1), ..., hottest
    int entries = 0;
    float hottest = 0.0f;

    VDBM_HOSTDEV Vec3 operator()(Vec3 x) const
    {
        if (map == EmissionMap::Uniform) return Vec3(1.0f);
        const float f = grid ? GridSampler(*grid)(x) : (*field)(x);
        if (map == EmissionMap::Field) return Vec3(f);
        const float u = clampf((offset + scale * f) / hottest, 0.0f, 1.0f) * float(entries - 1);
        const int i = u < float(entries - 1) ? int(u) : entries - 2;
        const float w = u - float(i);
        const BlackbodyEntry &a = blackbody[i], &b = blackbody[i + 1];
        const float logLuminance = a.logLuminance + w * (b.logLuminance - a.logLuminance);
        return (a.color * (1.0f - w) + b.color * w) * expf(logLuminance);
    }
};

/// Everything a ray needs besides the density: flat, copyable to the device as it is.
struct SceneView {
    CameraFrame camera;
    Medium medium;
    Emitter emitter;
    MarchSettings march;
    const Light* lights = nullptr;
    int lightCount = 0;
    Environment environment;
    int width = 0, height = 0;  ///< the frame's, which the camera's rays span
    /// The pixels rendered, [windowX, windowX + windowWidth) x [windowY, windowY +
    /// windowHeight) of the frame; the image holds them alone, rows top to bottom.
    int windowX = 0, windowY = 0, windowWidth = 0, windowHeight = 0;

    /// What lit samples gather light from: the lights, then the environment's directions.
    VDBM_HOSTDEV int sources() const { return lightCount + environment.samples; }
};

/// Densities that can tell how far an empty region reaches (grids) skip it: the march jumps to
/// the first sample index past it, so skipping changes no sample position, only which zero
/// samples are taken.
template <class D, class = void>
struct SkipsEmptySpace : std::false_type {
};
template <class D>
struct SkipsEmptySpace<D, std::void_t<decltype(std::declval<const D&>().emptyUntil(0.0f, 0.0f))>>
    : std::true_type {
};

/// Sample index to continue from after a sample at index i (position t0 + (i + u) dt) whose
/// density was at most minDensity: past the region where every density is that low, where
/// finding that region costs less than the samples it saves (skipPays).
template <class RaySampler>
VDBM_HOSTDEV VDBM_FORCEINLINE int nextSample(const RaySampler& density, float t0, float dt, float u,
                                             int i, float minDensity)
{
    if constexpr (SkipsEmptySpace<RaySampler>::value) {
        if (!density.skipPays(dt)) return i + 1;
        const float t = t0 + (float(i) + u) * dt;
        const float end = density.emptyUntil(t, minDensity);
        if (end > t) {
            const float k = ceilf((end - t0) / dt - u);
            if (k > float(i + 1)) return k > 2e9f ? 2000000000 : int(k);
        }
    }
    return i + 1;
}

/// Where a primary march goes after sample i, whose density was at most minDensity (`empty`)
/// or not. `skipTo` is this lane's own next sample: after an empty sample nextSample's (found
/// once per empty run), else i + 1; samples before it are known to be empty and are not taken.
/// The CPU, and the GPU unless `together`, goes there at once. `together` (GPU, primary rays
/// whose lit samples send shadow rays): the lanes of a warp that sample together advance
/// together, by the shortest of their own advances, so their lit samples, and the shadow rays
/// from them, come in the same iterations rather than one lane at a time while the rest wait
/// (docs/design.md, "Decisions"). Each lane still takes exactly the samples it takes on its
/// own, and the sums are the same; `skipTo` keeps a lane from walking its majorant cells again
/// at each step of the warp.
template <class RaySampler>
VDBM_HOSTDEV VDBM_FORCEINLINE int advance(const RaySampler& along, float t0, float dt, float u,
                                          int i, bool empty, float minDensity, bool together,
                                          int& skipTo)
{
    if constexpr (!SkipsEmptySpace<RaySampler>::value) {
        return i + 1;  // nothing skipped, nothing to wait for
    } else {
        if (i >= skipTo) skipTo = empty ? nextSample(along, t0, dt, u, i, minDensity) : i + 1;
#if defined(__CUDA_ARCH__)
        if (together) return i + int(__reduce_min_sync(__activemask(), unsigned(skipTo - i)));
#else
        (void)together;
#endif
        return skipTo;
    }
}

/// Calls f(Interval) for each part of the ray with t in [tmin, tmax] that is marched, in order,
/// until f returns false: the field's one clipped segment, or (meshbounded fields, field.h) the
/// inside intervals of its mesh within that segment.
template <class Density, class F>
VDBM_HOSTDEV VDBM_FORCEINLINE void forEachSegment(const Density& density, const Ray& ray,
                                                  float tmin, float tmax, F&& f)
{
    if constexpr (IsMeshBounded<Density>::value) {
        Interval hull;
        if (!density.inner.clip(ray, tmin, tmax, hull)) return;
        density.mesh.insideIntervals(ray, hull.t0, hull.t1, f);
    } else {
        Interval seg;
        if (density.clip(ray, tmin, tmax, seg)) f(seg);
    }
}

/// Ray samplers that clip their own ray to the field's box, in float (grids: GridRaySampler).
template <class A, class = void>
struct ClipsItself : std::false_type {
};
template <class A>
struct ClipsItself<
    A, std::void_t<decltype(std::declval<const A&>().clip(0.0f, 0.0f, std::declval<Interval&>()))>>
    : std::true_type {
};

/// forEachSegment for a shadow ray, whose origin is a sample inside the field: a ray sampler
/// that clips the ray itself does so in float (primary rays need the double-precision clip).
template <class Density, class Along, class F>
VDBM_HOSTDEV VDBM_FORCEINLINE void forEachShadowSegment(const Density& density, const Along& along,
                                                        const Ray& shadow, float tmax, F&& f)
{
    if constexpr (ClipsItself<Along>::value && !IsMeshBounded<Density>::value) {
        Interval seg;
        if (along.clip(0.0f, tmax, seg)) f(seg);
    } else {
        forEachSegment(density, shadow, 0.0f, tmax, f);
    }
}

struct RaySample {
    Vec3 radiance{0.0f};
    Vec3 transmittance{1.0f};
    uint64_t primarySamples = 0;  ///< density evaluations on the primary ray
    uint64_t shadowSamples = 0;   ///< density evaluations on shadow rays
};

/// Russian roulette on a march's transmittance (MarchSettings::roulette, threshold t > 0):
/// once weight * T falls below t (every channel), the march goes on with probability
/// q = weight * max_c T_c / t, its weight divided by q, or ends with weight 0. E[weight] stays
/// 1 at every step, so the expected radiance and transmittance are the plain march's, and an
/// opaque region costs a few steps instead of all of them; the price is noise where rays end.
/// With t = 0 the weight stays exactly 1 and nothing is drawn.
struct Roulette {
    float threshold = 0.0f, weight = 1.0f;
    float limit = 0.0f, logInverseLimit = kInf;  ///< t / weight, and -ln of it
    uint32_t key = 0, salt = 0;                  ///< draw n is hash(hash(key, salt), n)

    VDBM_HOSTDEV Roulette(float t, uint32_t rayKey, uint32_t raySalt)
        : threshold(t),
          limit(t),
          logInverseLimit(t > 0.0f ? -logf(t) : kInf),
          key(rayKey),
          salt(raySalt)
    {
    }

    /// After step n, which left transmittance `tr`: whether the march goes on.
    template <Attenuation A>
    VDBM_HOSTDEV VDBM_FORCEINLINE bool survives(const Transmittance<A>& tr, uint32_t n)
    {
        if (!(threshold > 0.0f) || !transmittanceBelow(tr, limit, logInverseLimit)) return true;
        const float q = maxComponent(tr.value()) / limit;
        if (hashToUnit(hashCombine(hashCombine(key, salt), n)) < q) {
            weight /= q;
            limit = threshold / weight;
            logInverseLimit = -logf(limit);
            return true;
        }
        weight = 0.0f;
        return false;
    }
};

/// Which lit steps of a primary ray gather light (MarchSettings::shadowRoulette, threshold
/// t > 0; 0: every step): a step whose weight w (the roulette's weight times T times the
/// step's alpha times the albedo, largest channel) is below t gathers, marching its shadow
/// rays, with probability w / t, its light counted t / w times; a step at or above t always
/// gathers. The steps are chosen systematically: one uniform offset per ray, and a step is
/// chosen where the running sum of w / t crosses an integer. Each step's odds are exactly
/// w / t, so the expectation is unchanged, while a ray gathers about once per t of its opacity
/// instead of at every step.
struct LitStepSelection {
    float threshold = 0.0f;
    float carry = 0.0f;  ///< the offset plus the sum of w / t so far, modulo 1

    VDBM_HOSTDEV LitStepSelection(float t, uint32_t rayKey)
        : threshold(t), carry(t > 0.0f ? hashToUnit(hashCombine(rayKey, 0x6c7373u)) : 0.0f)
    {
    }

    /// The factor by which the light of a step of weight w counts: 0 (not gathered), 1 or t / w.
    VDBM_HOSTDEV VDBM_FORCEINLINE float factor(float w)
    {
        if (!(w < threshold)) return 1.0f;
        const float m = w / threshold;
        carry += m;
        if (carry < 1.0f) return 0.0f;
        carry -= 1.0f;
        return 1.0f / m;
    }
};

/// Shadow transmittance by ratio or delta tracking over [0, tmax] of the shadow ray.
template <Estimator E, class Density, class Along>
VDBM_HOSTDEV inline Vec3 trackShadow(const Density& density, const Along& along, const Ray& shadow,
                                     float tmax, Vec3 sigmaT, uint32_t key, uint64_t& samples)
{
    static_assert(isTracking(E), "tracking estimators only");
    HashStream rng{key};
    Vec3 T{1.0f};
    const float sigmaMax = maxComponent(sigmaT);
    forEachShadowSegment(density, along, shadow, tmax, [&](const Interval& seg) {
        return forEachCollision(along, seg, sigmaMax, rng, samples,
                                [&](float, float rho, float sigmaBar) {
                                    if constexpr (E == Estimator::Delta) {
                                        if (!realCollision(rng, sigmaT.x * rho, sigmaBar))
                                            return true;
                                        T = Vec3(0.0f);
                                        return false;
                                    } else {
                                        return ratioStep(T, sigmaT, rho, sigmaBar, rng);
                                    }
                                });
    });
    return T;
}

/// Light arriving at x from light l without its shadow, E_l; the direction toward the light,
/// and the distance to it (infinite for a directional light).
VDBM_HOSTDEV inline Vec3 unshadowedLight(const Light& light, Vec3 x, Vec3& toLight, float& tmax)
{
    tmax = kInf;
    const Vec3 e = light.color * light.intensity;
    if (light.type != LightType::Point) {
        toLight = light.direction;
        return e;
    }
    const Vec3 d = light.position - x;
    const float dist2 = dot(d, d);
    tmax = sqrtf(dist2);
    toLight = d / tmax;
    return e * (1.0f / dist2);
}

/// Source `source` (SceneView::sources) seen from x on a ray along rayDir, without its shadow:
/// a light's E_l (unshadowedLight), or one of the environment's directions drawn from `key`,
/// its radiance over the density it was drawn with and over the directions per sample.
VDBM_HOSTDEV inline Vec3 unshadowedSource(const SceneView& s, int source, Vec3 x, Vec3 rayDir,
                                          uint32_t key, Vec3& toLight, float& tmax)
{
    if (source < s.lightCount) return unshadowedLight(s.lights[source], x, toLight, tmax);
    tmax = kInf;
    const EnvironmentSample e = s.environment.sample(
        rayDir, s.medium.g, hashToUnit(hashCombine(key, 0x656e31u)),
        hashToUnit(hashCombine(key, 0x656e32u)), hashToUnit(hashCombine(key, 0x656e33u)));
    toLight = e.toLight;
    return e.value * (1.0f / float(s.environment.samples));
}

/// The octaves' in-scattered light (Octaves) for light E with shadow transmittance T at cosine
/// cosTheta: sum over k of b^k phase(c^k g) E T^(a^k).
VDBM_HOSTDEV inline Vec3 octaveLight(const Octaves& o, Vec3 unshadowed, Vec3 T, float cosTheta,
                                     float g)
{
    Vec3 sum{0.0f};
    float ak = 1.0f, bk = 1.0f, ck = 1.0f;
    for (int k = 0; k < o.count; ++k) {
        const Vec3 Tk(powf(T.x, ak), powf(T.y, ak), powf(T.z, ak));
        sum += unshadowed * Tk * (bk * phaseHG(cosTheta, ck * g));
        ak *= o.a, bk *= o.b, ck *= o.c;
    }
    return sum;
}

/// Light arriving at a point from one light: E unshadowed, its shadow transmittance T, and the
/// direction toward the light. value() = E * T.
struct ArrivingLight {
    Vec3 unshadowed{0.0f};
    Vec3 shadow{1.0f};
    Vec3 toLight{0.0f};
    VDBM_HOSTDEV Vec3 value() const { return unshadowed * shadow; }
};

/// Light arriving at x, on a ray along rayDir, from source l (unshadowedSource). Its shadow
/// transmittance is estimated from x to where the shadow ray leaves the field (or reaches a
/// point light) with the primary ray's estimator: `shadowSteps` steps (march), majorant-sized
/// steps (adaptive) or tracking; march and adaptive use the primary ray's attenuation variant.
/// Without shadow rays it is 1.
template <Attenuation A, Estimator E = Estimator::March, class Density>
VDBM_HOSTDEV inline ArrivingLight lightArriving(const Density& density, const SceneView& s,
                                                int source, Vec3 x, Vec3 rayDir, uint32_t key,
                                                uint64_t& samples)
{
    ArrivingLight out;
    float tmax = kInf;
    out.unshadowed = unshadowedSource(s, source, x, rayDir, key, out.toLight, tmax);
    if (!s.march.marchesShadowRays()) return out;
    const Ray shadow{x, out.toLight};
    const auto along = alongRay(density, shadow);
    if constexpr (isTracking(E)) {
        out.shadow = trackShadow<E>(density, along, shadow, tmax, s.medium.sigmaT(), key, samples);
        return out;
    }
    const float u = s.march.jitter ? hashToUnit(key) : 0.5f;
    Transmittance<A> tr;
    const bool cutoff = s.march.cutoff > 0.0f;
    const float logInverseCutoff = cutoff ? -logf(s.march.cutoff) : kInf;
    Roulette roulette(s.march.roulette, key, 0x73726cu);
    uint64_t taken = 0;
    uint32_t stepBase = 0;  // steps of earlier spans: the roulette's draws go by step, not sample
    const float minDensity = s.march.minDensity;
    // n steps over [t0, t0 + length]: a segment (march) or a majorant span (adaptive).
    const auto marchSteps = [&](float t0, float length, int n) {
        const float dt = length / float(n);
        tr.begin(s.medium.sigmaT(), dt);
        for (int j = 0; j < n;) {
            const float rho = along(t0 + (float(j) + u) * dt);
            ++taken;
            if (rho > minDensity) {
                tr.add(rho);
                // The (biased) cutoff ends shadow rays too.
                if (cutoff && transmittanceBelow(tr, s.march.cutoff, logInverseCutoff))
                    return false;
                if (!roulette.survives(tr, stepBase + uint32_t(j))) return false;
                ++j;
            } else {
                j = nextSample(along, t0, dt, u, j, minDensity);
            }
        }
        stepBase += uint32_t(n);
        return true;
    };
    forEachShadowSegment(density, along, shadow, tmax, [&](const Interval& seg) {
        if constexpr (E == Estimator::Adaptive)
            return forEachAdaptiveSpan(
                along, seg, maxComponent(s.medium.sigmaT()), s.march.stepDepth, minDensity,
                [&] { return maxComponent(tr.value()); }, marchSteps);
        else
            return marchSteps(seg.t0, seg.length,
                              stepsFor(seg.length, s.march.shadowSteps, s.march.shadowStepSize));
    });
    samples += taken;
    out.shadow = tr.value() * roulette.weight;
    return out;
}

/// How a primary ray gathers the light in-scattered at its lit steps: an Inscatter policy.
/// InlineInscatter (the `inline` shadow strategy) sums, at each lit step x, the contributions of
/// sources first, first + stride, ... (SceneView::sources: lights and environment directions):
/// every source, one after another, by default; the CUDA `per-light` policy (march/lanes.cuh)
/// gives each lane of a group its own subset and adds the lanes' sums. It returns
/// sum_l phase(cos) * E_l * Tshadow_l, or with the octaves' transport (Octaves) sum_l
/// octaveLight.
///
/// A policy with kDealsSteps (the CUDA `per-step` strategy, march/lanes.cuh) is handed each lit
/// step instead, with the weight the step's in-scattered light takes (addStep), and the ray's
/// radiance at its end (endRay): it may march a step's shadow rays later, or on another lane,
/// so long as every step's weight * in-scattered light ends up in the radiance once. It also
/// reads the primary ray's samples (sample: the density at index i of n steps from t0; it may
/// read several indices at once, on several lanes), which must be the values inline reads.
struct InlineInscatter {
    static constexpr bool kAny = true;
    static constexpr bool kDealsSteps = false;
    int first = 0, stride = 1;
    template <Attenuation A, Estimator E = Estimator::March, class Density>
    VDBM_HOSTDEV Vec3 operator()(const Density& density, const SceneView& s, Vec3 x, Vec3 rayDir,
                                 uint32_t key, uint64_t& samples) const
    {
        Vec3 sum{0.0f};
        for (int l = first; l < s.sources(); l += stride) {
            const ArrivingLight a = lightArriving<A, E>(density, s, l, x, rayDir,
                                                        hashCombine(key, uint32_t(l)), samples);
            const float cosTheta = dot(a.toLight, rayDir);
            if (s.march.octaves.count > 1)
                sum += octaveLight(s.march.octaves, a.unshadowed, a.shadow, cosTheta, s.medium.g);
            else
                sum += a.value() * phaseHG(cosTheta, s.medium.g);
        }
        return sum;
    }
};

/// What the medium emits, an Emission policy: L_e(x), the radiance of its absorbing part
/// (sigma_a * density * L_e per unit length). NoEmission compiles no emission code in;
/// MediumEmission is the medium's colour where its emitter puts it (Emitter).
struct NoEmission {
    static constexpr bool kAny = false;
    VDBM_HOSTDEV Vec3 operator()(const SceneView&, Vec3) const { return Vec3(0.0f); }
};
struct MediumEmission {
    static constexpr bool kAny = true;
    VDBM_HOSTDEV Vec3 operator()(const SceneView& s, Vec3 x) const
    {
        return s.medium.emission * s.emitter(x);
    }
};

/// A scene without lights or environment directions: no shadow or in-scattering code is
/// compiled in.
struct NoInscatter {
    static constexpr bool kAny = false;
    static constexpr bool kDealsSteps = false;
    template <Attenuation A, Estimator E = Estimator::March, class Density>
    VDBM_HOSTDEV Vec3 operator()(const Density&, const SceneView&, Vec3, Vec3, uint32_t,
                                 uint64_t&) const
    {
        return Vec3(0.0f);
    }
};

/// Marches one primary ray with fixed steps per segment (march) or majorant-sized steps
/// (adaptive). `key` seeds the jitter hash of this ray.
template <Attenuation A, Estimator E = Estimator::March, class Density,
          class Inscatter = InlineInscatter, class Emission = NoEmission>
VDBM_HOSTDEV inline RaySample marchRay(const Density& density, const SceneView& s, const Ray& ray,
                                       uint32_t key, const Inscatter& inscatter = Inscatter{},
                                       const Emission& emission = Emission{})
{
    RaySample out;
    const float u = s.march.jitter ? hashToUnit(key) : 0.5f;
    const Vec3 sigmaT = s.medium.sigmaT();
    const Vec3 albedo = s.medium.albedo();
    [[maybe_unused]] const Vec3 absorbed = Vec3(1.0f) - albedo;  // emission: sigma_a / sigma_t
    const bool grey = sigmaT.x == sigmaT.y && sigmaT.y == sigmaT.z;
    const bool cutoff = s.march.cutoff > 0.0f;
    const float logInverseCutoff = cutoff ? -logf(s.march.cutoff) : kInf;
    Transmittance<A> tr;
    Roulette roulette(s.march.roulette, key, 0x70726cu);
    LitStepSelection selection(s.march.shadowRoulette, key);
    Vec3 radiance{0.0f};
    const auto along = alongRay(density, ray);
    uint64_t taken = 0;
    uint32_t stepBase = 0;  // steps of earlier segments: shadow-ray keys stay distinct
    const bool lit = Inscatter::kAny && s.sources() > 0;
    const bool together = lit && s.march.marchesShadowRays();  // advance: lanes in step
    [[maybe_unused]] Inscatter dealt = inscatter;  // a policy that deals out steps keeps them
    // n steps over [t0, t0 + length]: a segment (march) or a majorant span (adaptive).
    const auto marchSteps = [&](float t0, float length, int n) {
        if (n <= 0) return true;
        const float dt = length / float(n);
        tr.begin(sigmaT, dt);
        int skipTo = 0;  // advance: samples before it are known to be empty
        for (int i = 0; i < n;) {
            const float ti = t0 + (float(i) + u) * dt;
            const bool known = i < skipTo;  // known empty: only when lanes advance together
            float rho = 0.0f;
            if (!known) {
                if constexpr (Inscatter::kDealsSteps)
                    rho = dealt.sample(along, i, n, t0, dt, u);
                else
                    rho = along(ti);
            }
            taken += known ? 0 : 1;
            const bool empty = known || !(rho > s.march.minDensity);
            const int next =
                advance(along, t0, dt, u, i, empty, s.march.minDensity, together, skipTo);
            if (empty) {
                i = next;
                continue;
            }
            if (cutoff && transmittanceBelow(tr, s.march.cutoff, logInverseCutoff)) return false;
            if (lit || Emission::kAny) {
                const Vec3 stepAlpha =
                    grey ? Vec3(-expm1f(-sigmaT.x * rho * dt))
                         : Vec3(-expm1f(-sigmaT.x * rho * dt), -expm1f(-sigmaT.y * rho * dt),
                                -expm1f(-sigmaT.z * rho * dt));
                // weight * T: the roulette's weight is exactly 1 until it plays.
                const Vec3 weightT = tr.value() * roulette.weight;
                if constexpr (Emission::kAny)
                    radiance += weightT * stepAlpha * absorbed * emission(s, ray.at(ti));
                const Vec3 stepWeight = weightT * stepAlpha * albedo;
                const float chosen = lit ? selection.factor(maxComponent(stepWeight)) : 0.0f;
                if (chosen > 0.0f) {
                    const uint32_t stepKey = hashCombine(key, stepBase + uint32_t(i) + 1u);
                    if constexpr (Inscatter::kDealsSteps) {
                        dealt.template addStep<A, E>(density, s, ray.at(ti), ray.dir, stepKey,
                                                     stepWeight * chosen, radiance,
                                                     out.shadowSamples);
                    } else {
                        const Vec3 light = inscatter.template operator()<A, E>(
                            density, s, ray.at(ti), ray.dir, stepKey, out.shadowSamples);
                        radiance += stepWeight * chosen * light;
                    }
                }
            }
            tr.add(rho);
            if (!roulette.survives(tr, stepBase + uint32_t(i))) return false;
            i = next;
        }
        stepBase += uint32_t(n);
        return true;
    };
    forEachSegment(density, ray, 0.0f, kInf, [&](const Interval& seg) {
        if constexpr (E == Estimator::Adaptive)
            return forEachAdaptiveSpan(
                along, seg, maxComponent(sigmaT), s.march.stepDepth, s.march.minDensity,
                [&] { return maxComponent(tr.value()); }, marchSteps);
        else
            return marchSteps(seg.t0, seg.length,
                              stepsFor(seg.length, s.march.steps, s.march.stepSize));
    });
    if constexpr (Inscatter::kDealsSteps)
        dealt.template endRay<A, E>(density, s, ray.dir, radiance, out.shadowSamples);
    out.transmittance = tr.value() * roulette.weight;
    out.primarySamples += taken;
    out.radiance = radiance;
    return out;
}

/// One primary ray by ratio or delta tracking (tracking.h): radiance and transmittance with
/// the expectations of the march's sums, without their step bias. `key` seeds its streams.
template <Attenuation A, Estimator E, class Density, class Inscatter = InlineInscatter,
          class Emission = NoEmission>
VDBM_HOSTDEV inline RaySample trackRay(const Density& density, const SceneView& s, const Ray& ray,
                                       uint32_t key, const Inscatter& inscatter = Inscatter{},
                                       const Emission& emission = Emission{})
{
    static_assert(isTracking(E), "tracking estimators only");
    RaySample out;
    const Vec3 sigmaT = s.medium.sigmaT();
    const float sigmaMax = maxComponent(sigmaT);
    HashStream rng{hashCombine(key, 0x74726bu)};
    Vec3 T{1.0f}, radiance{0.0f};
    const auto along = alongRay(density, ray);
    const bool lit = Inscatter::kAny && s.sources() > 0;
    uint32_t collision = 0;  // tentative collisions with density: keys of their shadow rays
    forEachSegment(density, ray, 0.0f, kInf, [&](const Interval& seg) {
        return forEachCollision(
            along, seg, sigmaMax, rng, out.primarySamples, [&](float t, float rho, float sigmaBar) {
                if (!(rho > 0.0f)) return true;  // a null collision of weight 1
                ++collision;
                // Light in-scattered at the collision, through this collision's shadow rays.
                const auto inscattered = [&] {
                    return inscatter.template operator()<A, E>(density, s, ray.at(t), ray.dir,
                                                               hashCombine(key, collision),
                                                               out.shadowSamples);
                };
                if constexpr (E == Estimator::Delta) {
                    // A real collision scatters (albedo) or absorbs, and what absorbs emits.
                    if (!realCollision(rng, sigmaT.x * rho, sigmaBar)) return true;
                    if (lit) radiance = s.medium.albedo() * inscattered();
                    if constexpr (Emission::kAny)
                        radiance += (Vec3(1.0f) - s.medium.albedo()) * emission(s, ray.at(t));
                    T = Vec3(0.0f);
                    return false;
                } else {
                    if (lit) radiance += T * s.medium.sigmaS * (rho / sigmaBar) * inscattered();
                    if constexpr (Emission::kAny)
                        radiance += T * s.medium.sigmaA * (rho / sigmaBar) * emission(s, ray.at(t));
                    return ratioStep(T, sigmaT, rho, sigmaBar, rng);
                }
            });
    });
    out.radiance = radiance;
    out.transmittance = T;
    return out;
}

}  // namespace vdbm
