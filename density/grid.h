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
    VDBM_HOSTDEV explicit GridSampler(const GridField& f) : mField(f), mAcc(f.grid->getAccessor())
    {
    }

    VDBM_HOSTDEV float operator()(Vec3 world) const
    {
        const nanovdb::Vec3f ijk =
            mField.grid->worldToIndexF(nanovdb::Vec3f(world.x, world.y, world.z));
        return nanovdb::SampleFromVoxels<Accessor, 1, false>(mAcc)(ijk) * mField.scale;
    }
    VDBM_HOSTDEV bool clip(const Ray& r, float tmin, float tmax, Interval& out) const
    {
        return mField.clip(r, tmin, tmax, out);
    }

    /// The t up to which the density along the ray is certainly zero, starting from the point at
    /// t (returns t itself where the point lies in an occupied node). A node is empty when it is
    /// an inactive zero tile or background, or a leaf whose maximum is <= 0. Trilinear samples at
    /// p read voxels floor(p) and floor(p) + 1, so an empty node of dimension D at lo is empty
    /// for samples in [lo, lo + D - 1) only.
    VDBM_HOSTDEV float emptyUntil(const Ray& r, float t) const
    {
        if (!mField.skipEmpty) return t;
        const Ray ir = mField.indexRay(r);
        const Vec3 p = ir.at(t);
        const nanovdb::Coord ijk(int(floorf(p.x)), int(floorf(p.y)), int(floorf(p.z)));
        int dim = int(mAcc.getDim(ijk, ir));  // the ray argument is unused by NanoVDB
        if (dim == 1) {
            const auto* leaf = mAcc.probeLeaf(ijk);
            if (!leaf || leaf->maximum() > 0.0f) return t;
            dim = 8;
        } else if (mAcc.getValue(ijk) != 0.0f) {
            return t;  // a constant tile with density
        }
        const int mask = ~(dim - 1);
        const Vec3 lo(float(ijk[0] & mask), float(ijk[1] & mask), float(ijk[2] & mask));
        const Bounds empty{lo, lo + Vec3(float(dim - 1))};
        Interval seg;
        if (!clipRay(ir, empty, t, kInf, seg)) return t;
        return seg.t1;
    }

private:
    using Accessor = nanovdb::DefaultReadAccessor<float>;
    const GridField& mField;
    Accessor mAcc;
};

VDBM_HOSTDEV inline GridSampler makeSampler(const GridField& f) { return GridSampler(f); }

}  // namespace vdbm
