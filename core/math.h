// Small host/device vector math: the vocabulary of every per-sample function.
#pragma once

#include "core/hostdev.h"

#include <cmath>
#include <cstdint>

namespace vdbm {

constexpr float kPi = 3.14159265358979323846f;
constexpr float kInf = 3.402823466e+38f;

struct Vec3 {
    float x = 0, y = 0, z = 0;
    VDBM_HOSTDEV constexpr Vec3() = default;
    VDBM_HOSTDEV constexpr Vec3(float a, float b, float c) : x(a), y(b), z(c) {}
    VDBM_HOSTDEV explicit constexpr Vec3(float s) : x(s), y(s), z(s) {}
    VDBM_HOSTDEV float operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
    VDBM_HOSTDEV float& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
};

VDBM_HOSTDEV VDBM_FORCEINLINE Vec3 operator+(Vec3 a, Vec3 b)
{
    return {a.x + b.x, a.y + b.y, a.z + b.z};
}
VDBM_HOSTDEV VDBM_FORCEINLINE Vec3 operator-(Vec3 a, Vec3 b)
{
    return {a.x - b.x, a.y - b.y, a.z - b.z};
}
VDBM_HOSTDEV VDBM_FORCEINLINE Vec3 operator-(Vec3 a) { return {-a.x, -a.y, -a.z}; }
VDBM_HOSTDEV VDBM_FORCEINLINE Vec3 operator*(Vec3 a, Vec3 b)
{
    return {a.x * b.x, a.y * b.y, a.z * b.z};
}
VDBM_HOSTDEV VDBM_FORCEINLINE Vec3 operator*(Vec3 a, float s)
{
    return {a.x * s, a.y * s, a.z * s};
}
VDBM_HOSTDEV VDBM_FORCEINLINE Vec3 operator*(float s, Vec3 a) { return a * s; }
VDBM_HOSTDEV VDBM_FORCEINLINE Vec3 operator/(Vec3 a, Vec3 b)
{
    return {a.x / b.x, a.y / b.y, a.z / b.z};
}
VDBM_HOSTDEV VDBM_FORCEINLINE Vec3 operator/(Vec3 a, float s) { return a * (1.0f / s); }
VDBM_HOSTDEV VDBM_FORCEINLINE Vec3& operator+=(Vec3& a, Vec3 b) { return a = a + b; }
VDBM_HOSTDEV VDBM_FORCEINLINE Vec3& operator*=(Vec3& a, Vec3 b) { return a = a * b; }

VDBM_HOSTDEV VDBM_FORCEINLINE float dot(Vec3 a, Vec3 b)
{
    return a.x * b.x + a.y * b.y + a.z * b.z;
}
VDBM_HOSTDEV VDBM_FORCEINLINE Vec3 cross(Vec3 a, Vec3 b)
{
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
VDBM_HOSTDEV VDBM_FORCEINLINE float length(Vec3 a) { return sqrtf(dot(a, a)); }
VDBM_HOSTDEV VDBM_FORCEINLINE Vec3 normalize(Vec3 a) { return a / length(a); }
VDBM_HOSTDEV VDBM_FORCEINLINE float minf(float a, float b) { return a < b ? a : b; }
VDBM_HOSTDEV VDBM_FORCEINLINE float maxf(float a, float b) { return a > b ? a : b; }
VDBM_HOSTDEV VDBM_FORCEINLINE float clampf(float v, float lo, float hi)
{
    return minf(maxf(v, lo), hi);
}
VDBM_HOSTDEV VDBM_FORCEINLINE Vec3 vmin(Vec3 a, Vec3 b)
{
    return {minf(a.x, b.x), minf(a.y, b.y), minf(a.z, b.z)};
}
VDBM_HOSTDEV VDBM_FORCEINLINE Vec3 vmax(Vec3 a, Vec3 b)
{
    return {maxf(a.x, b.x), maxf(a.y, b.y), maxf(a.z, b.z)};
}
VDBM_HOSTDEV VDBM_FORCEINLINE float maxComponent(Vec3 a) { return maxf(a.x, maxf(a.y, a.z)); }
VDBM_HOSTDEV VDBM_FORCEINLINE float minComponent(Vec3 a) { return minf(a.x, minf(a.y, a.z)); }
/// Rec. 709 luminance of linear sRGB: the second row of sRGB's RGB-to-XYZ matrix.
VDBM_HOSTDEV VDBM_FORCEINLINE float luminance(Vec3 c)
{
    return 0.2126729f * c.x + 0.7151522f * c.y + 0.0721750f * c.z;
}

/// A product rounded on its own, never fused into an fma by the compiler: compensated arithmetic
/// needs the exact error of this very rounding. (Host code is built with -ffp-contract=off.)
VDBM_HOSTDEV VDBM_FORCEINLINE float mulRn(float a, float b)
{
#ifdef __CUDA_ARCH__
    return __fmul_rn(a, b);
#else
    return a * b;
#endif
}

struct Ray {
    Vec3 origin;
    Vec3 dir;  ///< unit length
    VDBM_HOSTDEV Vec3 at(float t) const { return origin + dir * t; }
};

/// Axis-aligned box in world space; empty when lo > hi on any axis.
struct Bounds {
    Vec3 lo{kInf, kInf, kInf};
    Vec3 hi{-kInf, -kInf, -kInf};
    VDBM_HOSTDEV bool empty() const { return lo.x > hi.x || lo.y > hi.y || lo.z > hi.z; }
    VDBM_HOSTDEV Bounds merged(const Bounds& b) const { return {vmin(lo, b.lo), vmax(hi, b.hi)}; }
    VDBM_HOSTDEV Bounds intersected(const Bounds& b) const
    {
        return {vmax(lo, b.lo), vmin(hi, b.hi)};
    }
    VDBM_HOSTDEV bool contains(Vec3 p) const
    {
        return p.x >= lo.x && p.x <= hi.x && p.y >= lo.y && p.y <= hi.y && p.z >= lo.z &&
               p.z <= hi.z;
    }
};

/// The part [t0, t1] of a ray inside a region. `length` is t1 - t0 taken before t0 and t1 were
/// rounded to float: far from the origin their rounding (an ulp of t) would otherwise be a large
/// relative error of a short chord, and so of its optical depth.
struct Interval {
    float t0 = 0.0f, t1 = 0.0f, length = 0.0f;
};

VDBM_HOSTDEV inline Interval makeInterval(double t0, double t1)
{
    return {float(t0), float(t1), float(t1 - t0)};
}

/// Slab test in double precision: the part of the ray with t in [tmin, tmax] inside the box.
/// Returns false on a miss. A ray parallel to a slab is inside it or misses.
VDBM_HOSTDEV inline bool clipRay(const Ray& ray, const Bounds& box, float tmin, float tmax,
                                 Interval& out)
{
    double lo = tmin, hi = tmax;
    for (int a = 0; a < 3; ++a) {
        const double o = ray.origin[a], d = ray.dir[a];
        if (d == 0.0) {
            if (o < box.lo[a] || o > box.hi[a]) return false;
            continue;
        }
        double t0 = (double(box.lo[a]) - o) / d, t1 = (double(box.hi[a]) - o) / d;
        if (t0 > t1) {
            const double s = t0;
            t0 = t1;
            t1 = s;
        }
        lo = t0 > lo ? t0 : lo;
        hi = t1 < hi ? t1 : hi;
    }
    if (!(lo < hi)) return false;
    out = makeInterval(lo, hi);
    return true;
}

/// The part of the ray with t in [tmin, tmax] inside a sphere (double precision quadratic).
VDBM_HOSTDEV inline bool clipSphere(const Ray& ray, Vec3 center, float radius, float tmin,
                                    float tmax, Interval& out)
{
    const double ox = double(ray.origin.x) - center.x, oy = double(ray.origin.y) - center.y,
                 oz = double(ray.origin.z) - center.z;
    const double dx = ray.dir.x, dy = ray.dir.y, dz = ray.dir.z;
    const double a = dx * dx + dy * dy + dz * dz;
    const double b = (ox * dx + oy * dy + oz * dz) / a;
    const double c = (ox * ox + oy * oy + oz * oz - double(radius) * radius) / a;
    const double disc = b * b - c;
    if (!(disc > 0.0)) return false;
    const double root = sqrt(disc);
    double t0 = -b - root, t1 = -b + root;
    t0 = t0 > tmin ? t0 : tmin;
    t1 = t1 < tmax ? t1 : tmax;
    if (!(t0 < t1)) return false;
    out = makeInterval(t0, t1);
    return true;
}

/// Counter-based hash (PCG output function): the same sequence on every backend.
VDBM_HOSTDEV VDBM_FORCEINLINE uint32_t pcgHash(uint32_t v)
{
    const uint32_t state = v * 747796405u + 2891336453u;
    const uint32_t word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}

VDBM_HOSTDEV VDBM_FORCEINLINE uint32_t hashCombine(uint32_t a, uint32_t b)
{
    return pcgHash(a ^ (b + 0x9e3779b9u + (a << 6) + (a >> 2)));
}

/// Uniform float in [0, 1) from a hash.
VDBM_HOSTDEV VDBM_FORCEINLINE float hashToUnit(uint32_t h)
{
    return float(h >> 8) * (1.0f / 16777216.0f);
}

}  // namespace vdbm
