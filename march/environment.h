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

/// Rec. 709 luminance of linear sRGB.
VDBM_HOSTDEV inline float luminance(Vec3 c)
{
    return 0.2126729f * c.x + 0.7151522f * c.y + 0.0721750f * c.z;
}

/// A lat-long (equirectangular) map in OpenEXR's convention (ImfEnvmap.h): column x spans
/// longitude +pi (left edge) to -pi (right edge), row y latitude +pi/2 (top) to -pi/2; longitude
/// 0 at latitude 0 looks along +z, longitude pi/2 along +x, latitude pi/2 is +y. Texels are
/// constant over their cell. Sampling draws a cell with probability proportional to its
/// luminance times the sine of its polar angle (its solid angle), a row by `rowCdf` (height + 1
/// values from 0 to 1), then a column by that row's `columnCdf` (width + 1 values), and a
/// uniform point in the cell; the density over the sphere is then
///     pdf(w) = luminance(cell) sin(theta_cell) * pdfScale / sin(theta(w)),
/// pdfScale = width height / (2 pi^2 sum over cells of luminance sin(theta_cell)).
struct EnvironmentMap {
    const Vec3* texels = nullptr;  ///< rows top to bottom, radiance (times the intensity)
    const float* rowCdf = nullptr;
    const float* columnCdf = nullptr;
    int width = 0, height = 0;
    float pdfScale = 0.0f;

    /// The cell a direction (in the map's frame) falls in.
    VDBM_HOSTDEV void cell(Vec3 d, int& column, int& row, float& sinTheta) const
    {
        const float longitude = atan2f(d.x, d.z);
        const float polar = acosf(clampf(d.y, -1.0f, 1.0f));  // 0 at +y
        column = clampi(int((kPi - longitude) * (float(width) / (2.0f * kPi))), 0, width - 1);
        row = clampi(int(polar * (float(height) / kPi)), 0, height - 1);
        sinTheta = sinf(polar);
    }
    VDBM_HOSTDEV VDBM_NOINLINE Vec3 radiance(Vec3 d) const
    {
        int column, row;
        float sinTheta;
        cell(d, column, row, sinTheta);
        return texels[size_t(row) * size_t(width) + size_t(column)];
    }
    /// pdf(w) of sample(), per steradian.
    VDBM_HOSTDEV float pdf(Vec3 d) const
    {
        int column, row;
        float sinTheta;
        cell(d, column, row, sinTheta);
        const float sinCell = sinf(kPi * (float(row) + 0.5f) / float(height));
        const float l = luminance(texels[size_t(row) * size_t(width) + size_t(column)]);
        return l * sinCell * pdfScale / maxf(sinTheta, 1e-7f);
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
struct Environment {
    EnvironmentType type = EnvironmentType::None;
    Vec3 color{0.0f};
    Vec3 horizon{0.0f};
    float cosRotation = 1.0f, sinRotation = 0.0f;
    EnvironmentMap map;
    int samples = 0;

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
    /// bright source nor a sharp phase lobe is missed.
    VDBM_HOSTDEV EnvironmentSample sample(Vec3 rayDir, float g, float u0, float u1, float u2) const
    {
        EnvironmentSample out;
        if (type != EnvironmentType::Map) {
            out.toLight = sampleHG(rayDir, g, u0, u1);
            out.value = radiance(out.toLight) * (1.0f / phaseHG(dot(out.toLight, rayDir), g));
            return out;
        }
        out.toLight = u2 < 0.5f ? fromMap(map.sample(u0, u1)) : sampleHG(rayDir, g, u0, u1);
        const Vec3 inMap = toMap(out.toLight);
        const float pdf = 0.5f * map.pdf(inMap) + 0.5f * phaseHG(dot(out.toLight, rayDir), g);
        out.value = map.radiance(inMap) * (1.0f / pdf);
        return out;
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
