// Majorants of a grid's density and the one walk over them. Empty-space skipping, the adaptive
// march and ratio/delta tracking all read a ray's spans through MajorantIterator (as pbrt-v4's
// DDAMajorantIterator or NanoVDB's HDDA serve every caller).
#pragma once

#include "core/math.h"

#include <cstddef>

namespace vdbm {

/// Upper bounds of a grid's trilinear density on a dense array of cells, 2^shift voxels on a
/// side (8, the leaf size, or more where the grid is large), in index space. A cell's value is
/// the largest voxel over the cell and one voxel layer beyond its high face on each axis
/// ([lo, lo + 2^shift] inclusive): every trilinear sample at a point in the cell reads only
/// those voxels, so no sample there exceeds it. Outside the array every sample is 0. Values are
/// voxel values, before the field's scale. Built on the host (density/grid_tables.h); valid
/// where `values` is (host or device memory).
struct MajorantGrid {
    const float* values = nullptr;  ///< n[0] * n[1] * n[2] cells, z fastest
    int n[3] = {0, 0, 0};
    int origin[3] = {0, 0, 0};  ///< index-space low corner of cell (0, 0, 0)
    int shift = 3;

    VDBM_HOSTDEV size_t index(int x, int y, int z) const
    {
        return (size_t(x) * size_t(n[1]) + size_t(y)) * size_t(n[2]) + size_t(z);
    }
    VDBM_HOSTDEV float at(int x, int y, int z) const { return values[index(x, y, z)]; }
};

/// The majorant cells an index-space ray crosses from t on, one at a time (an Amanatides-Woo
/// walk): bound() is at least every density sample in the current span (a cell's value times
/// the field's scale), exit() is the t where the ray leaves it, advance() steps into the next.
/// A point on a face belongs to the cell the ray enters, so no span is empty. Cells outside the
/// array bound 0; once the ray has left the array for good, the last span reaches to infinity
/// (exit() is kInf). A constant iterator is one span of `bound` over the whole ray.
class MajorantIterator {
public:
    VDBM_HOSTDEV explicit MajorantIterator(float bound) : mBound(bound), mDone(true) {}

    /// `invDir`: the ray's inverse direction per axis, 0 where the direction is 0.
    VDBM_HOSTDEV MajorantIterator(const MajorantGrid& m, float scale, const Ray& ray, Vec3 invDir,
                                  float t)
        : mValues(m.values), mScale(scale)
    {
        const Vec3 p = ray.at(t);
        const float size = float(1 << m.shift), invSize = 1.0f / size;
        const int stride[3] = {m.n[1] * m.n[2], m.n[2], 1};
        for (int a = 0; a < 3; ++a) {
            const float inv = invDir[a];
            const float local = (p[a] - float(m.origin[a])) * invSize;
            // Clamped one cell beyond the array: outside, every cell bounds 0.
            const float cell =
                clampf(inv < 0.0f ? ceilf(local) - 1.0f : floorf(local), -1.0f, float(m.n[a]));
            mCell[a] = int(cell);
            mN[a] = m.n[a];
            mStep[a] = inv > 0.0f ? 1 : (inv < 0.0f ? -1 : 0);
            mStride[a] = mStep[a] * stride[a];
            const float face = float(m.origin[a]) + size * (cell + (inv > 0.0f ? 1.0f : 0.0f));
            mNext[a] = inv != 0.0f ? t + (face - p[a]) * inv : kInf;
            mDelta[a] = inv != 0.0f ? size * fabsf(inv) : kInf;
            const bool below = mCell[a] < 0, above = mCell[a] >= m.n[a];
            if (below || above) mOutside |= 1u << a;
            // Outside on an axis the ray does not move back across: it never enters again.
            if ((below && mStep[a] <= 0) || (above && mStep[a] >= 0)) mDone = true;
        }
        mIndex = (int64_t(mCell[0]) * m.n[1] + mCell[1]) * int64_t(m.n[2]) + mCell[2];
        load();
    }

    VDBM_HOSTDEV float bound() const { return mBound; }
    VDBM_HOSTDEV float exit() const
    {
        return mDone ? kInf : minf(mNext[0], minf(mNext[1], mNext[2]));
    }
    VDBM_HOSTDEV void advance()
    {
        if (mDone) return;
        const int a =
            mNext[0] < mNext[1] ? (mNext[0] < mNext[2] ? 0 : 2) : (mNext[1] < mNext[2] ? 1 : 2);
        mCell[a] += mStep[a];
        mIndex += mStride[a];
        mNext[a] += mDelta[a];
        // Only axis a moved: it entered the array, or left it for good.
        if (mCell[a] < 0 || mCell[a] >= mN[a]) {
            mOutside |= 1u << a;
            mDone = true;
        } else {
            mOutside &= ~(1u << a);
        }
        load();
    }

private:
    VDBM_HOSTDEV VDBM_FORCEINLINE void load()
    {
        mBound = mOutside || mDone ? 0.0f : mValues[mIndex] * mScale;
    }

    const float* mValues = nullptr;
    float mScale = 1.0f, mBound = 0.0f;
    bool mDone = false;
    unsigned mOutside = 0;  ///< axes on which the current cell lies outside the array
    int64_t mIndex = 0;     ///< the current cell's index in the array (where inside)
    int mCell[3] = {0, 0, 0}, mStep[3] = {0, 0, 0}, mN[3] = {0, 0, 0};
    int64_t mStride[3] = {0, 0, 0};  ///< index change of one step along each axis
    float mNext[3] = {kInf, kInf, kInf}, mDelta[3] = {kInf, kInf, kInf};
};

}  // namespace vdbm
