// Gradient noise and fBm, table-free so the same code runs in kernels.
#pragma once

#include "core/math.h"

namespace vdbm {

VDBM_HOSTDEV VDBM_FORCEINLINE float fade(float t)
{
    return t * t * t * (t * (t * 6.0f - 15.0f) + 10.0f);
}
VDBM_HOSTDEV VDBM_FORCEINLINE float lerpf(float a, float b, float t) { return a + t * (b - a); }

/// Dot product of the lattice point's pseudo-random gradient (one of 12 cube edges, as in
/// Perlin's improved noise) with the offset (x, y, z) from that point.
VDBM_HOSTDEV VDBM_FORCEINLINE VDBM_ALWAYS_INLINE float gradDot(int ix, int iy, int iz,
                                                               uint32_t seed, float x, float y,
                                                               float z)
{
    const uint32_t h = pcgHash(uint32_t(ix) * 73856093u ^ uint32_t(iy) * 19349663u ^
                               uint32_t(iz) * 83492791u ^ seed) %
                       12u;
    const float u = h < 8u ? x : y;
    const float v = h < 4u ? y : z;
    return ((h & 1u) ? -u : u) + ((h & 2u) ? -v : v);
}

/// Perlin gradient noise, clamped to [-1, 1] so that bounds derived from it are exact.
VDBM_HOSTDEV inline float gradientNoise(Vec3 p, uint32_t seed)
{
    const float fx = floorf(p.x), fy = floorf(p.y), fz = floorf(p.z);
    const int ix = int(fx), iy = int(fy), iz = int(fz);
    const float x = p.x - fx, y = p.y - fy, z = p.z - fz;
    const float u = fade(x), v = fade(y), w = fade(z);
    const float n =
        lerpf(lerpf(lerpf(gradDot(ix, iy, iz, seed, x, y, z),
                          gradDot(ix + 1, iy, iz, seed, x - 1, y, z), u),
                    lerpf(gradDot(ix, iy + 1, iz, seed, x, y - 1, z),
                          gradDot(ix + 1, iy + 1, iz, seed, x - 1, y - 1, z), u),
                    v),
              lerpf(lerpf(gradDot(ix, iy, iz + 1, seed, x, y, z - 1),
                          gradDot(ix + 1, iy, iz + 1, seed, x - 1, y, z - 1), u),
                    lerpf(gradDot(ix, iy + 1, iz + 1, seed, x, y - 1, z - 1),
                          gradDot(ix + 1, iy + 1, iz + 1, seed, x - 1, y - 1, z - 1), u),
                    v),
              w);
    return clampf(n, -1.0f, 1.0f);
}

/// The bound on |fbm| = |sum_k gain^k * noise(p * lacunarity^k)| for the given octaves and
/// gain (|noise| <= 1).
VDBM_HOSTDEV inline float fbmBound(int octaves, float gain)
{
    float sum = 0.0f, amp = 1.0f;
    for (int k = 0; k < octaves; ++k) {
        sum += amp;
        amp *= gain;
    }
    return sum;
}

}  // namespace vdbm
