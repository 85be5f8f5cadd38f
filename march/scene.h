// The flat, device-copyable description of what is rendered: camera, lights, medium and the
// march settings. Built on the host from a scene file; nothing here allocates.
#pragma once

#include "core/math.h"
#include "core/names.h"
#include "march/attenuation.h"

namespace vdbm {

enum class Projection : uint8_t { Perspective, Orthographic };
inline constexpr EnumName<Projection> kProjectionNames[] = {
    {"perspective", Projection::Perspective}, {"orthographic", Projection::Orthographic}};

/// Pinhole or orthographic camera. `fovDegrees` is horizontal; `frameWidth` is the orthographic
/// view's width in world units. The image's vertical extent follows from the aspect ratio.
struct Camera {
    Projection projection = Projection::Perspective;
    Vec3 position{0, 0, 5};
    Vec3 lookAt{0, 0, 0};
    Vec3 up{0, 1, 0};
    float fovDegrees = 40.0f;
    float frameWidth = 2.0f;
};

/// The camera reduced to what ray generation needs.
struct CameraFrame {
    Projection projection = Projection::Perspective;
    Vec3 origin, forward, right, up;
    float halfWidth = 1.0f;  // tan(fov/2) for perspective, frame/2 for orthographic
    float halfHeight = 1.0f;

    static CameraFrame make(const Camera& c, int width, int height)
    {
        CameraFrame f;
        f.projection = c.projection;
        f.origin = c.position;
        f.forward = normalize(c.lookAt - c.position);
        f.right = normalize(cross(f.forward, c.up));
        f.up = cross(f.right, f.forward);
        f.halfWidth = c.projection == Projection::Perspective
                          ? tanf(0.5f * c.fovDegrees * kPi / 180.0f)
                          : 0.5f * c.frameWidth;
        f.halfHeight = f.halfWidth * float(height) / float(width);
        return f;
    }

    /// Ray through image position (px, py) in pixels, measured from the top-left corner.
    VDBM_HOSTDEV Ray ray(float px, float py, int width, int height) const
    {
        const float u = (2.0f * px / float(width) - 1.0f) * halfWidth;
        const float v = (1.0f - 2.0f * py / float(height)) * halfHeight;
        if (projection == Projection::Orthographic) return {origin + right * u + up * v, forward};
        return {origin, normalize(forward + right * u + up * v)};
    }
};

enum class LightType : uint8_t { Directional, Point };
inline constexpr EnumName<LightType> kLightTypeNames[] = {{"directional", LightType::Directional},
                                                          {"point", LightType::Point}};

/// A light. Directional: `direction` points from the scene toward the light (as vdb_render's
/// -lightdir), irradiance color * intensity. Point: radiant intensity color * intensity,
/// falling off with the inverse square of the distance.
struct Light {
    LightType type = LightType::Directional;
    Vec3 direction{0, 1, 0};  // unit, toward the light
    Vec3 position;
    Vec3 color{1, 1, 1};
    float intensity = 1.0f;
};

/// Extinction and scattering per unit density, per RGB channel, the Henyey-Greenstein g, and
/// the radiance L_e its absorbing part emits: sigma_a * density * L_e per unit length
/// (integrator.h, "Emission").
struct Medium {
    Vec3 sigmaA{0.0f};
    Vec3 sigmaS{1.0f};
    float g = 0.0f;
    Vec3 emission{0.0f};
    VDBM_HOSTDEV Vec3 sigmaT() const { return sigmaA + sigmaS; }
    /// Whether any light is emitted: an emitting colour, and absorption to emit it.
    VDBM_HOSTDEV bool emits() const
    {
        return maxComponent(emission) > 0.0f && maxComponent(sigmaA * emission) > 0.0f;
    }
    VDBM_HOSTDEV Vec3 albedo() const
    {
        const Vec3 t = sigmaT();
        return {t.x > 0 ? sigmaS.x / t.x : 0.0f, t.y > 0 ? sigmaS.y / t.y : 0.0f,
                t.z > 0 ? sigmaS.z / t.z : 0.0f};
    }
};

/// How an emitting medium's radiance varies in space (Emitter, integrator.h): not at all; as a
/// procedural field's value (an emission field times the colour); or as the blackbody colour
/// and brightness of the temperature a procedural field maps to.
enum class EmissionMap : uint8_t { Uniform, Field, Temperature };
inline constexpr EnumName<EmissionMap> kEmissionMapNames[] = {
    {"uniform", EmissionMap::Uniform},
    {"field", EmissionMap::Field},
    {"temperature", EmissionMap::Temperature}};

/// Henyey-Greenstein phase function; cosTheta between the light's travel direction and the
/// scattered direction. Integrates to 1 over the sphere.
VDBM_HOSTDEV inline float phaseHG(float cosTheta, float g)
{
    const float denom = 1.0f + g * g - 2.0f * g * cosTheta;
    return (1.0f - g * g) / (4.0f * kPi * denom * sqrtf(denom));
}

/// Two unit vectors that make (e1, e2, n) an orthonormal basis (Duff et al. 2017).
VDBM_HOSTDEV VDBM_FORCEINLINE void orthonormalBasis(Vec3 n, Vec3& e1, Vec3& e2)
{
    const float sign = n.z >= 0.0f ? 1.0f : -1.0f;
    const float a = -1.0f / (sign + n.z);
    const float b = n.x * n.y * a;
    e1 = Vec3(1.0f + sign * n.x * n.x * a, sign * b, -sign * n.x);
    e2 = Vec3(b, sign + n.y * n.y * a, -n.y);
}

/// Cosine between the travel direction and the scattered one, drawn from the Henyey-Greenstein
/// phase function by inverting its distribution (u in [0, 1)).
VDBM_HOSTDEV inline float sampleHGCosine(float g, float u)
{
    if (fabsf(g) < 1e-3f) return 1.0f - 2.0f * u;
    const float s = (1.0f - g * g) / (1.0f - g + 2.0f * g * u);
    return clampf((1.0f + g * g - s * s) / (2.0f * g), -1.0f, 1.0f);
}

/// A direction scattered from the travel direction d, drawn from the phase function: its
/// density over the sphere is phaseHG(dot(d, result), g).
VDBM_HOSTDEV inline Vec3 sampleHG(Vec3 d, float g, float u0, float u1)
{
    const float cosTheta = sampleHGCosine(g, u0);
    const float sinTheta = sqrtf(maxf(0.0f, 1.0f - cosTheta * cosTheta));
    const float phi = 2.0f * kPi * u1;
    Vec3 e1, e2;
    orthonormalBasis(d, e1, e2);
    return normalize(e1 * (sinTheta * cosf(phi)) + e2 * (sinTheta * sinf(phi)) + d * cosTheta);
}

/// How transmittance and in-scattering are estimated along primary and shadow rays
/// (integrator.h, tracking.h; docs/accuracy.md compares them):
///   march      fixed steps per segment (midpoints, or jittered): biased by O(dt^2), no noise
///   adaptive   fixed-step marching whose step follows the majorant cells: each step's optical
///              depth is at most `stepDepth`, empty cells take no step
///   ratio      ratio tracking against the majorants: unbiased, noisy, weights per channel
///   delta      delta tracking: unbiased, binary transmittance, grey media only
/// Path is the path tracer's own (march/path.h: spectral tracking of free flights, ratio-tracked
/// shadow rays): chosen by Transport::Path, never by name.
enum class Estimator : uint8_t { March, Adaptive, Ratio, Delta, Path };

/// The estimators' names in scenes, flags and results.
inline constexpr EnumName<Estimator> kEstimatorNames[] = {{"march", Estimator::March},
                                                          {"adaptive", Estimator::Adaptive},
                                                          {"ratio", Estimator::Ratio},
                                                          {"delta", Estimator::Delta}};

inline const char* estimatorName(Estimator e)
{
    return e == Estimator::Path ? "path" : nameIn(kEstimatorNames, e);
}

/// What light transport is computed:
///   single   single scattering (and emission) with the estimator MarchSettings::estimator
///   octaves  single scattering plus the multiple-scattering approximation of Wrenninge et al.
///            (MarchSettings::octaves; march and adaptive): fast, biased
///   path     volumetric path tracing (march/path.h): up to MarchSettings::bounces scattering
///            events, unbiased
enum class Transport : uint8_t { Single, Octaves, Path };
inline constexpr EnumName<Transport> kTransportNames[] = {
    {"single", Transport::Single}, {"octaves", Transport::Octaves}, {"path", Transport::Path}};
inline const char* transportName(Transport t) { return nameIn(kTransportNames, t); }

/// The transport a request for `bounces` takes where it names none: path for more than one
/// bounce, else `otherwise`.
inline Transport transportForBounces(int bounces, Transport otherwise)
{
    return bounces > 1 ? Transport::Path : otherwise;
}

/// Whether the estimator is a tracking one (no steps, no attenuation arithmetic, no cutoffs).
VDBM_HOSTDEV inline constexpr bool isTracking(Estimator e)
{
    return e == Estimator::Ratio || e == Estimator::Delta;
}

/// The multiple-scattering approximation of Wrenninge et al. (2015, "Oz: the great and
/// volumetric"): at each lit step, octave k < count adds b^k * phase(c^k g) * E * T^(a^k), T the
/// light's shadow transmittance: light that scattered many times arrives less attenuated (a),
/// weaker (b) and less peaked (c). One octave is single scattering.
struct Octaves {
    /// Octaves where the approximation is asked for by name alone.
    static constexpr int kApproximation = 4;
    int count = 1;
    float a = 0.5f;  ///< attenuation: the shadow's optical depth scales by a^k
    float b = 0.5f;  ///< contribution
    float c = 0.5f;  ///< eccentricity: g scales by c^k
};

/// How rays are marched.
struct MarchSettings {
    Estimator estimator = Estimator::March;
    float stepDepth = 0.1f;       ///< adaptive: the most optical depth one step may hold
    int steps = 128;              ///< primary steps per segment (used when stepSize == 0)
    float stepSize = 0.0f;        ///< primary step length in world units; > 0 overrides steps
    int shadowSteps = 32;         ///< steps per shadow ray; 0 renders without shadows
    float shadowStepSize = 0.0f;  ///< shadow step length in world units; > 0 overrides shadowSteps
    Attenuation attenuation = Attenuation::OpticalDepth;
    bool jitter = false;  ///< hashed per-ray offset of the sample positions instead of midpoints
    float cutoff = 0.0f;  ///< stop a ray when every channel of T falls below this (0: never)
    /// Russian roulette on T (march and adaptive): once every channel of T, times the weight,
    /// falls below this, a ray goes on with probability weight * T / roulette, reweighted, or
    /// ends (integrator.h, Roulette). Unbiased; 0: off.
    float roulette = 0.0f;
    /// Russian roulette on shadow rays (march and adaptive): a lit step whose weight (the share
    /// of the pixel it can light: T times its alpha times the albedo) is below this casts its
    /// shadow rays with probability weight / shadowRoulette, its light reweighted (integrator.h,
    /// LitStepSelection). Unbiased; 0: every lit step casts them.
    float shadowRoulette = 0.0f;
    float minDensity = 0.0f;  ///< samples at or below this density count as empty (vdb_render's
                              ///< density cutoff; 0: only zero is empty)
    int spp = 1;              ///< samples per pixel
    uint32_t seed = 0;
    int firstSample = 0;   ///< index of this render's first sample (a pass of several)
    int pixelSamples = 0;  ///< a pixel's samples over all passes (0: spp); over 1 jitters them
    Transport transport = Transport::Single;
    int bounces = 1;  ///< path: the most scattering events a path takes
    Octaves octaves;  ///< octaves: the approximation's settings

    /// Whether lit samples march shadow rays (else lights arrive unshadowed).
    VDBM_HOSTDEV bool marchesShadowRays() const { return shadowSteps > 0 || shadowStepSize > 0.0f; }
};

/// Steps of a segment of length `len`: a count, or a step length when one is given.
VDBM_HOSTDEV inline int stepsFor(float len, int count, float stepSize)
{
    if (stepSize > 0.0f) {
        const float n = ceilf(len / stepSize);
        return n < 1.0f ? 1 : (n > 1e9f ? 1000000000 : int(n));
    }
    return count;
}

}  // namespace vdbm
