// The NanoVDB grid field: trilinear density from a float grid, in host or device memory.
//
// A grid maps world to index space by its (affine) transform; the ray's parameter t is the same
// in both spaces when the index-space ray keeps the untransformed direction length, so clipping
// and empty-space queries are done in index space and their t used directly.
#pragma once

#include "march/math.h"

#include <nanovdb/NanoVDB.h>
#include <nanovdb/util/SampleFromVoxels.h>

namespace vdbm {

/// What the integrator needs of a grid: the grid itself (pointer valid on the side that samples
/// it), a density scale, and the index-space box outside which trilinear samples are zero.
struct GridField {
    const nanovdb::FloatGrid* grid = nullptr;
    float scale = 1.0f;
    float maxValue = 0.0f;  ///< largest voxel value times scale
    Bounds indexBox;        ///< [min - 1, max + 1] of the active voxels: the trilinear support
    Bounds worldBox;        ///< world AABB of indexBox
    bool skipEmpty = true;  ///< skip empty nodes along rays (same sample positions either way)

    VDBM_HOSTDEV Bounds bounds() const { return worldBox; }
    VDBM_HOSTDEV float maxDensity() const { return maxValue; }

    VDBM_HOSTDEV Ray indexRay(const Ray& r) const
    {
        const nanovdb::Vec3f o =
            grid->worldToIndexF(nanovdb::Vec3f(r.origin.x, r.origin.y, r.origin.z));
        const nanovdb::Vec3f d = grid->worldToIndexDirF(nanovdb::Vec3f(r.dir.x, r.dir.y, r.dir.z));
        return {Vec3(o[0], o[1], o[2]), Vec3(d[0], d[1], d[2])};
    }
    VDBM_HOSTDEV bool clip(const Ray& r, float tmin, float tmax, Interval& out) const
    {
        return clipRay(indexRay(r), indexBox, tmin, tmax, out);
    }
};

/// A per-thread view of a GridField: holds the NanoVDB accessor (node cache).
class GridSampler {
public:
    using Accessor = nanovdb::DefaultReadAccessor<float>;
    using Leaf = nanovdb::NanoLeaf<float>;

    VDBM_HOSTDEV explicit GridSampler(const GridField& f) : mField(f), mAcc(f.grid->getAccessor())
    {
    }

    /// Trilinear density at index-space position p: voxels floor(p) and floor(p) + 1. When the
    /// 2x2x2 stencil lies in one leaf (7 of 8 positions per axis) its values are read from the
    /// leaf directly instead of through eight accessor look-ups.
    VDBM_HOSTDEV float atIndex(Vec3 p) const
    {
        const float fx = floorf(p.x), fy = floorf(p.y), fz = floorf(p.z);
        const nanovdb::Coord ijk{int(fx), int(fy), int(fz)};
        const float u = p.x - fx, v = p.y - fy, w = p.z - fz;
        float c[8];
        const Leaf* leaf = mAcc.probeLeaf(ijk);
        if (leaf && (ijk[0] & 7) < 7 && (ijk[1] & 7) < 7 && (ijk[2] & 7) < 7) {
            const float* vals = leaf->data()->mValues;
            const uint32_t n = Leaf::CoordToOffset(ijk);
            c[0] = vals[n], c[1] = vals[n + 1], c[2] = vals[n + 8], c[3] = vals[n + 9];
            c[4] = vals[n + 64], c[5] = vals[n + 65], c[6] = vals[n + 72], c[7] = vals[n + 73];
        } else {
            for (int k = 0; k < 8; ++k)
                c[k] = mAcc.getValue(nanovdb::Coord(ijk[0] + ((k >> 2) & 1),
                                                    ijk[1] + ((k >> 1) & 1), ijk[2] + (k & 1)));
        }
        // c[k] with k = 4x + 2y + z.
        const float x00 = c[0] + w * (c[1] - c[0]), x01 = c[2] + w * (c[3] - c[2]);
        const float x10 = c[4] + w * (c[5] - c[4]), x11 = c[6] + w * (c[7] - c[6]);
        const float y0 = x00 + v * (x01 - x00), y1 = x10 + v * (x11 - x10);
        return (y0 + u * (y1 - y0)) * mField.scale;
    }

    VDBM_HOSTDEV float operator()(Vec3 world) const
    {
        const nanovdb::Vec3f ijk =
            mField.grid->worldToIndexF(nanovdb::Vec3f(world.x, world.y, world.z));
        return atIndex(Vec3(ijk[0], ijk[1], ijk[2]));
    }
    VDBM_HOSTDEV bool clip(const Ray& r, float tmin, float tmax, Interval& out) const
    {
        return mField.clip(r, tmin, tmax, out);
    }
    VDBM_HOSTDEV const GridField& field() const { return mField; }

    /// For a point p (index space) on index ray ir at parameter t: whether p's node is empty,
    /// and the t where the ray leaves the region that answer holds for. A node is empty when it
    /// is an inactive zero tile or background, or a leaf whose maximum is <= 0. Trilinear
    /// samples at p read voxels floor(p) and floor(p) + 1, so an empty node of dimension D at lo
    /// is empty for samples in [lo, lo + D - 1) only; an occupied one is answered for [lo, lo + D).
    VDBM_HOSTDEV bool nodeAt(const Ray& ir, float t, float& tEnd) const
    {
        const Vec3 p = ir.at(t);
        const nanovdb::Coord ijk(int(floorf(p.x)), int(floorf(p.y)), int(floorf(p.z)));
        int dim = int(mAcc.getDim(ijk, ir));  // the ray argument is unused by NanoVDB
        bool empty;
        if (dim == 1) {
            const Leaf* leaf = mAcc.probeLeaf(ijk);
            empty = leaf && leaf->maximum() <= 0.0f;
            dim = 8;
        } else {
            empty = mAcc.getValue(ijk) == 0.0f;
        }
        const int mask = ~(dim - 1);
        const Vec3 lo(float(ijk[0] & mask), float(ijk[1] & mask), float(ijk[2] & mask));
        const Bounds node{lo, lo + Vec3(float(dim - (empty ? 1 : 0)))};
        Interval seg;
        tEnd = clipRay(ir, node, t, kInf, seg) ? seg.t1 : t;
        return empty;
    }

private:
    const GridField& mField;
    Accessor mAcc;
};

/// A grid sampled along one ray, in index space: the world-to-index map is applied once per
/// ray, and empty-space answers are remembered until the ray leaves the node they hold for.
class GridRaySampler {
public:
    VDBM_HOSTDEV GridRaySampler(const GridSampler& s, const Ray& world)
        : mS(s), mRay(s.field().indexRay(world))
    {
    }

    VDBM_HOSTDEV float operator()(float t) const { return mS.atIndex(mRay.at(t)); }

    /// The t up to which the density is certainly zero, starting from the point at t (t itself
    /// where that point's node is occupied). Only asked after a zero sample.
    VDBM_HOSTDEV float emptyUntil(float t) const
    {
        if (!mS.field().skipEmpty || t < mOccupiedUntil) return t;
        float end;
        if (mS.nodeAt(mRay, t, end)) return end;
        mOccupiedUntil = end;
        return t;
    }

private:
    const GridSampler& mS;
    Ray mRay;
    mutable float mOccupiedUntil = -kInf;
};

VDBM_HOSTDEV inline GridRaySampler alongRay(const GridSampler& s, const Ray& r)
{
    return GridRaySampler(s, r);
}

VDBM_HOSTDEV inline GridSampler makeSampler(const GridField& f) { return GridSampler(f); }

}  // namespace vdbm
