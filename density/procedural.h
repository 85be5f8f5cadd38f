// Procedural density fields. Each is a small functor usable on host and device:
//   float operator()(Vec3 worldPos)  density at a point (>= 0)
//   Bounds bounds()                  conservative world box outside which density is 0
//   float maxDensity()               an upper bound of the density
//   bool clip(ray, tmin, tmax, out)  the part of the ray where density may be non-zero
#pragma once

#include "core/math.h"
#include "density/noise.h"

namespace vdbm {

/// Constant density inside an axis-aligned box.
struct ConstantBox {
    Bounds box;
    float density = 1.0f;
    VDBM_HOSTDEV float operator()(Vec3 p) const { return box.contains(p) ? density : 0.0f; }
    VDBM_HOSTDEV Bounds bounds() const { return box; }
    VDBM_HOSTDEV float maxDensity() const { return density; }
    VDBM_HOSTDEV bool clip(const Ray& r, float tmin, float tmax, Interval& out) const
    {
        return clipRay(r, bounds(), tmin, tmax, out);
    }
};

/// Constant density inside a sphere.
struct ConstantSphere {
    Vec3 center;
    float radius = 1.0f;
    float density = 1.0f;
    VDBM_HOSTDEV float operator()(Vec3 p) const
    {
        const Vec3 d = p - center;
        return dot(d, d) <= radius * radius ? density : 0.0f;
    }
    VDBM_HOSTDEV Bounds bounds() const { return {center - Vec3(radius), center + Vec3(radius)}; }
    VDBM_HOSTDEV float maxDensity() const { return density; }
    VDBM_HOSTDEV bool clip(const Ray& r, float tmin, float tmax, Interval& out) const
    {
        return clipSphere(r, center, radius, tmin, tmax, out);
    }
};

/// A sphere of constant density with a spherical region cut out of it (density 0 inside the
/// cut). `edge` > 0 softens both surfaces over that world distance (smoothstep).
struct SphereCutout {
    Vec3 center;
    float radius = 1.0f;
    Vec3 cutCenter;
    float cutRadius = 0.5f;
    float density = 1.0f;
    float edge = 0.0f;

    VDBM_HOSTDEV static float step(float signedDist, float width)
    {
        // 1 inside (signedDist < 0), 0 outside; a smoothstep band of `width` when width > 0.
        if (width <= 0.0f) return signedDist <= 0.0f ? 1.0f : 0.0f;
        const float t = clampf(0.5f - signedDist / width, 0.0f, 1.0f);
        return t * t * (3.0f - 2.0f * t);
    }
    VDBM_HOSTDEV float operator()(Vec3 p) const
    {
        const float inOuter = step(length(p - center) - radius, edge);
        if (inOuter == 0.0f) return 0.0f;
        const float inCut = step(length(p - cutCenter) - cutRadius, edge);
        return density * inOuter * (1.0f - inCut);
    }
    VDBM_HOSTDEV Bounds bounds() const
    {
        const float r = radius + 0.5f * edge;
        return {center - Vec3(r), center + Vec3(r)};
    }
    VDBM_HOSTDEV float maxDensity() const { return density; }
    VDBM_HOSTDEV bool clip(const Ray& r, float tmin, float tmax, Interval& out) const
    {
        return clipSphere(r, center, radius + 0.5f * edge, tmin, tmax, out);
    }
};

/// Fractal noise cloud shaped by an ellipsoidal falloff:
///   shape(p) = 1 - |(p - center) / radii|        (1 at the centre, 0 on the ellipsoid)
///   v(p)     = shape(p) + amplitude * fbm(warp(p) * frequency)
///   rho(p)   = density * clamp((v - threshold) / (1 - threshold), 0, 1)
/// warp(p) = p + warp * noise3(p * frequency) when warp > 0 (domain warping).
struct NoiseCloud {
    Vec3 center;
    Vec3 radii{1, 1, 1};
    float density = 1.0f;
    float frequency = 2.0f;
    int octaves = 5;
    float lacunarity = 2.0f;
    float gain = 0.5f;
    float amplitude = 0.5f;
    float threshold = 0.3f;
    float warp = 0.0f;
    uint32_t seed = 0;

    VDBM_HOSTDEV float operator()(Vec3 p) const
    {
        const Vec3 q = (p - center) / radii;
        const float shape = 1.0f - length(q);
        // Outside the support the noise cannot lift v over the threshold: skip it.
        if (shape + amplitude * fbmBound(octaves, gain) <= threshold) return 0.0f;
        Vec3 s = p * frequency;
        if (warp > 0.0f) {
            s = s + Vec3(gradientNoise(s, seed + 101u), gradientNoise(s, seed + 202u),
                         gradientNoise(s, seed + 303u)) *
                        warp;
        }
        // fbm octave by octave (noise.h), stopping once the octaves left (each |noise| <= 1)
        // cannot bring v back over the threshold, nor below 1 where it is already over: the
        // result is then exactly 0 or density. The margin covers the sums' rounding.
        constexpr float kMargin = 1e-4f;
        float sum = 0.0f, amp = 1.0f, rest = fbmBound(octaves, gain);
        for (int k = 0; k < octaves; ++k) {
            sum += amp * gradientNoise(s, seed + uint32_t(k) * 1013u);
            rest -= amp;
            if (k + 1 < octaves) {
                const float reach = amplitude * rest + kMargin;
                if (shape + amplitude * sum + reach <= threshold) return 0.0f;
                if (shape + amplitude * sum - reach >= 1.0f) return density;
            }
            s = s * lacunarity;
            amp *= gain;
        }
        const float v = shape + amplitude * sum;
        return density * clampf((v - threshold) / (1.0f - threshold), 0.0f, 1.0f);
    }
    /// shape >= threshold - amplitude * bound(fbm)  <=>  |q| <= 1 - threshold + amplitude * bound.
    VDBM_HOSTDEV Bounds bounds() const
    {
        const float k = maxf(0.0f, 1.0f - threshold + amplitude * fbmBound(octaves, gain));
        return {center - radii * k, center + radii * k};
    }
    VDBM_HOSTDEV float maxDensity() const { return density; }
    VDBM_HOSTDEV bool clip(const Ray& r, float tmin, float tmax, Interval& out) const
    {
        return clipRay(r, bounds(), tmin, tmax, out);
    }
};

/// One exponential fog layer: rho(y) = density * exp(-(y - base) / falloff).
struct FogLayer {
    float density = 0.1f;
    float base = 0.0f;
    float falloff = 1.0f;
};

/// Layered height fog: the sum of up to kMaxLayers exponential layers inside a box.
struct LayeredFog {
    static constexpr int kMaxLayers = 8;
    Bounds box;
    FogLayer layers[kMaxLayers];
    int count = 0;

    VDBM_HOSTDEV float operator()(Vec3 p) const
    {
        if (!box.contains(p)) return 0.0f;
        float sum = 0.0f;
        for (int i = 0; i < count; ++i)
            sum += layers[i].density * expf(-(p.y - layers[i].base) / layers[i].falloff);
        return sum;
    }
    VDBM_HOSTDEV Bounds bounds() const { return box; }
    /// The density is largest at the bottom of the box.
    VDBM_HOSTDEV float maxDensity() const
    {
        float sum = 0.0f;
        for (int i = 0; i < count; ++i)
            sum += layers[i].density * expf(-(box.lo.y - layers[i].base) / layers[i].falloff);
        return sum;
    }
    VDBM_HOSTDEV bool clip(const Ray& r, float tmin, float tmax, Interval& out) const
    {
        return clipRay(r, bounds(), tmin, tmax, out);
    }
};

/// Density linear in position inside a box: rho = max(0, offset + dot(gradient, p)). Exists for
/// the linear-ramp closed form of the tests.
struct LinearRamp {
    Bounds box;
    float offset = 0.0f;
    Vec3 gradient{0, 1, 0};
    VDBM_HOSTDEV float operator()(Vec3 p) const
    {
        return box.contains(p) ? maxf(0.0f, offset + dot(gradient, p)) : 0.0f;
    }
    VDBM_HOSTDEV Bounds bounds() const { return box; }
    VDBM_HOSTDEV float maxDensity() const
    {
        // A linear function is largest at a corner of the box.
        float m = 0.0f;
        for (int c = 0; c < 8; ++c) {
            const Vec3 q{(c & 1) ? box.hi.x : box.lo.x, (c & 2) ? box.hi.y : box.lo.y,
                         (c & 4) ? box.hi.z : box.lo.z};
            m = maxf(m, offset + dot(gradient, q));
        }
        return m;
    }
    VDBM_HOSTDEV bool clip(const Ray& r, float tmin, float tmax, Interval& out) const
    {
        return clipRay(r, bounds(), tmin, tmax, out);
    }
};

}  // namespace vdbm
