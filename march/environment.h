// Light from infinitely far away (docs/design.md, "Environment"): a constant radiance, a
// two-colour gradient sky, or a lat-long EXR map. Primary rays that leave the medium see it
// times their transmittance; lit samples gather it by sampling directions (Environment::sample)
// with a shadow ray toward each. Flat and copyable to the device; the map's texels and tables
// are host or device pointers, as the backend renders.
#pragma once

#include "core/math.h"
#include "core/names.h"
#include "march/scene.h"

namespace vdbm {

enum class EnvironmentType : uint8_t { None, Constant, Gradient, Map };
inline constexpr EnumName<EnvironmentType> kEnvironmentTypeNames[] = {
    {"none", EnvironmentType::None},
    {"constant", EnvironmentType::Constant},
    {"gradient", EnvironmentType::Gradient},
    {"map", EnvironmentType::Map}};

/// A lat-long (equirectangular) map in OpenEXR's convention (ImfEnvmap.h): column x spans
/// longitude +pi (left edge) to -pi (right edge), row y latitude +pi/2 (top) to -pi/2; longitude
/// 0 at latitude 0 looks along +z, longitude pi/2 along +x, latitude pi/2 is +y. The radiance is
/// bilinear between texel centres (wrapping in longitude, clamped at the poles). Sampling draws
/// a cell with probability proportional to its weight (mapEnvironment: the luminance under the
/// [1 6 1] / 8 filter, what the bilinear radiance averages to over the cell) times the sine of
/// its polar angle (its solid angle): a row by `rowCdf` (height + 1 values from 0 to 1), a
/// column by that row's `columnCdf` (width + 1 values), then a uniform point in the cell. The
/// density over the sphere is then, from the tables themselves (exactly what is sampled),
///     pdf(w) = P(row) P(column | row) width height / (2 pi^2 sin(theta(w))).
/// Within a cell the radiance still varies where the density does not; the phase function's
/// half of the mixture (Environment::sample) bounds what that costs.
struct EnvironmentMap {
    const Vec3* texels = nullptr;  ///< rows top to bottom, radiance (times the intensity)
    const float* rowCdf = nullptr;
    const float* columnCdf = nullptr;
    int width = 0, height = 0;

    /// Where a direction (in the map's frame) falls, in texels: x in [0, width) from the left
    /// edge, y in [0, height] from the top; and its polar angle (0 at +y).
    VDBM_HOSTDEV void texelCoordinates(Vec3 d, float& x, float& y, float& polar) const
    {
        polar = acosf(clampf(d.y, -1.0f, 1.0f));
        x = (kPi - atan2f(d.x, d.z)) * (float(width) / (2.0f * kPi));
        y = polar * (float(height) / kPi);
    }
    /// The cell a direction (in the map's frame) falls in, and its polar angle.
    VDBM_HOSTDEV void cell(Vec3 d, int& column, int& row, float& polar) const
    {
        float x, y;
        texelCoordinates(d, x, y, polar);
        column = clampi(int(x), 0, width - 1);
        row = clampi(int(y), 0, height - 1);
    }
    VDBM_HOSTDEV VDBM_NOINLINE Vec3 radiance(Vec3 d) const
    {
        float x, y, polar;
        texelCoordinates(d, x, y, polar);
        x -= 0.5f, y -= 0.5f;  // from texel centres
        const float fx = floorf(x), fy = floorf(y);
        const float tx = x - fx, ty = y - fy;
        int c0 = int(fx) % width;
        if (c0 < 0) c0 += width;
        const int c1 = c0 + 1 == width ? 0 : c0 + 1;
        const int r0 = clampi(int(fy), 0, height - 1), r1 = clampi(int(fy) + 1, 0, height - 1);
        const Vec3* top = texels + size_t(r0) * size_t(width);
        const Vec3* bottom = texels + size_t(r1) * size_t(width);
        return (top[c0] * (1.0f - tx) + top[c1] * tx) * (1.0f - ty) +
               (bottom[c0] * (1.0f - tx) + bottom[c1] * tx) * ty;
    }
    /// pdf(w) of sample(), per steradian.
    VDBM_HOSTDEV float pdf(Vec3 d) const
    {
        int column, row;
        float polar;
        cell(d, column, row, polar);
        const float* columns = columnCdf + size_t(row) * size_t(width + 1);
        const float p = (rowCdf[row + 1] - rowCdf[row]) * (columns[column + 1] - columns[column]);
        return p * (float(width) * float(height) / (2.0f * kPi * kPi)) / maxf(sinf(polar), 1e-7f);
    }
    /// A direction (in the map's frame) drawn with density pdf() from u0, u1 in [0, 1).
    VDBM_HOSTDEV Vec3 sample(float u0, float u1) const
    {
        const float v = invertCdf(rowCdf, height, u0);
        const int row = clampi(int(v), 0, height - 1);
        const float u = invertCdf(columnCdf + size_t(row) * size_t(width + 1), width, u1);
        const float polar = kPi * v / float(height);
        const float longitude = kPi - 2.0f * kPi * u / float(width);
        const float sinTheta = sinf(polar);
        return {sinTheta * sinf(longitude), cosf(polar), sinTheta * cosf(longitude)};
    }

private:
    VDBM_HOSTDEV static int clampi(int v, int lo, int hi)
    {
        return v < lo ? lo : (v > hi ? hi : v);
    }
    /// Where in [0, n] the piecewise-linear inverse of cdf (n + 1 values) puts u: the cell index
    /// plus the fraction of u through the cell's span.
    VDBM_HOSTDEV static float invertCdf(const float* cdf, int n, float u)
    {
        int lo = 0, hi = n;  // cdf[lo] <= u < cdf[hi]
        while (hi - lo > 1) {
            const int mid = (lo + hi) / 2;
            if (cdf[mid] <= u)
                lo = mid;
            else
                hi = mid;
        }
        const float span = cdf[lo + 1] - cdf[lo];
        const float f = span > 0.0f ? (u - cdf[lo]) / span : 0.5f;
        return float(lo) + clampf(f, 0.0f, 0.99999994f);
    }
};

/// One direction toward the environment, as a lit sample gathers it: `value` is the radiance
/// over the density it was drawn with; times the phase function and the shadow transmittance it
/// estimates the in-scattered light.
struct EnvironmentSample {
    Vec3 toLight{0.0f};
    Vec3 value{0.0f};
};

/// The environment: radiance L(w) arriving from direction w (toward the environment).
///   constant   L = color
///   gradient   L = horizon + (color - horizon) max(w_y, 0): `color` at the zenith (+y), the
///              horizon colour at and below the horizon
///   map        a lat-long map (EnvironmentMap), turned by `rotation` radians about +y
/// `samples` directions per lit sample estimate the in-scattered environment light (0: it
/// lights nothing directly; the path transport reaches it by escaping paths).
/// `withEscapes`: the path transport's map, which is reached both ways: by `samples` map
/// directions at each scattering event and by the path's own phase-sampled direction where it
/// escapes. Each strategy is weighted by the balance heuristic (sample(), escapeWeight()).
struct Environment {
    EnvironmentType type = EnvironmentType::None;
    Vec3 color{0.0f};
    Vec3 horizon{0.0f};
    float cosRotation = 1.0f, sinRotation = 0.0f;
    EnvironmentMap map;
    int samples = 0;
    bool withEscapes = false;

    VDBM_HOSTDEV bool any() const { return type != EnvironmentType::None; }

    VDBM_HOSTDEV Vec3 radiance(Vec3 w) const
    {
        switch (type) {
            case EnvironmentType::Constant:
                return color;
            case EnvironmentType::Gradient:
                return horizon + (color - horizon) * maxf(w.y, 0.0f);
            case EnvironmentType::Map:
                return map.radiance(toMap(w));
            case EnvironmentType::None:
                break;
        }
        return Vec3(0.0f);
    }

    /// A direction for a lit sample seen along rayDir through a phase function of asymmetry g,
    /// from three uniform numbers. Constant and gradient skies draw it from the phase function
    /// (for a constant sky value * phase is exactly L). A map draws from the map or from the
    /// phase function with probability 1/2 each, and divides by the mixture's density
    /// (0.5 pdf_map + 0.5 phase: the balance heuristic of one sample), so that neither a small
    /// bright source nor a sharp phase lobe is missed. With escapes (withEscapes) the phase
    /// function's share is the path's own next direction: the map is always drawn, and its
    /// N = `samples` directions weighted against that one, each value is L N / (N pdf_map +
    /// phase).
    VDBM_HOSTDEV EnvironmentSample sample(Vec3 rayDir, float g, float u0, float u1, float u2) const
    {
        EnvironmentSample out;
        if (type != EnvironmentType::Map) {
            out.toLight = sampleHG(rayDir, g, u0, u1);
            out.value = radiance(out.toLight) * (1.0f / phaseHG(dot(out.toLight, rayDir), g));
            return out;
        }
        const bool fromMapAlone = withEscapes || u2 < 0.5f;
        out.toLight = fromMapAlone ? fromMap(map.sample(u0, u1)) : sampleHG(rayDir, g, u0, u1);
        const Vec3 inMap = toMap(out.toLight);
        const float phase = phaseHG(dot(out.toLight, rayDir), g);
        const float n = float(samples);
        const float scale = withEscapes ? n / (n * map.pdf(inMap) + phase)
                                        : 1.0f / (0.5f * map.pdf(inMap) + 0.5f * phase);
        out.value = map.radiance(inMap) * scale;
        return out;
    }

    /// The balance heuristic's weight of an escaping path's radiance along w, drawn at its last
    /// scattering event with density `phase` (1 unless withEscapes).
    VDBM_HOSTDEV float escapeWeight(Vec3 w, float phase) const
    {
        if (!withEscapes) return 1.0f;
        return phase / (float(samples) * map.pdf(toMap(w)) + phase);
    }

    /// A world direction in the map's frame (turned back by the rotation), and the reverse.
    VDBM_HOSTDEV Vec3 toMap(Vec3 w) const
    {
        return {w.x * cosRotation - w.z * sinRotation, w.y, w.x * sinRotation + w.z * cosRotation};
    }
    VDBM_HOSTDEV Vec3 fromMap(Vec3 m) const
    {
        return {m.x * cosRotation + m.z * sinRotation, m.y, -m.x * sinRotation + m.z * cosRotation};
    }
};

}  // namespace vdbm
