// The NanoVDB grid field: trilinear density from a float grid, in host or device memory.
//
// A grid maps world to index space by its (affine) transform; the ray's parameter t is the same
// in both spaces when the index-space ray keeps the untransformed direction length, so clipping
// and empty-space queries are done in index space and their t used directly.
#pragma once

#include "core/math.h"
#include "density/majorant.h"

#include <nanovdb/NanoVDB.h>
#include <nanovdb/util/SampleFromVoxels.h>

namespace vdbm {

/// The grid's voxels as bricks: a dense array over 8^3 blocks of the grid's index box (one
/// block more below it and one voxel beyond it above, the trilinear support) whose entry is
/// either a brick number k, the block's voxels [lo, lo + 9)^3 at bricks[k * 729] (its 8^3 and
/// the layer of its high neighbours, so every trilinear stencil based in the block is in its
/// brick), or ~k where all of those voxels equal tiles[k] (a tile's value, or the background).
/// A sample is then one array read and eight reads from one brick, with no special case at
/// block faces (a third of all stencils cross one) and no tree descent or accessor
/// cache (about 60 bytes a thread, registers on the GPU). Outside the array every voxel is the
/// background. Built on the host (volume/); valid where `cells`, `bricks` and `tiles` are.
/// Without cells (a grid too large for the array or its bricks), voxels are read through the
/// tree.
struct BrickTable {
    static constexpr int kSide = 9, kVoxels = kSide * kSide * kSide;
    const int32_t* cells = nullptr;  ///< n[0] * n[1] * n[2] blocks, z fastest
    const float* bricks = nullptr;   ///< brickCount * kVoxels values, z fastest in a brick
    const float* tiles = nullptr;    ///< the values of constant blocks
    uint32_t brickCount = 0, tileCount = 0;
    int n[3] = {0, 0, 0};
    int origin[3] = {0, 0, 0};  ///< index-space low corner of block (0, 0, 0), a multiple of 8
    float background = 0.0f;

    VDBM_HOSTDEV size_t index(int x, int y, int z) const
    {
        return (size_t(x) * size_t(n[1]) + size_t(y)) * size_t(n[2]) + size_t(z);
    }
};

/// What the integrator needs of a grid: the grid itself (pointer valid on the side that samples
/// it), a density scale, the index-space box outside which trilinear samples are zero, and the
/// majorants that let rays skip regions with nothing to see.
struct GridField {
    const nanovdb::FloatGrid* grid = nullptr;
    float scale = 1.0f;
    float maxValue = 0.0f;  ///< largest voxel value times scale
    Bounds indexBox;        ///< [min - 1, max + 1] of the active voxels: the trilinear support
    Bounds worldBox;        ///< world AABB of indexBox
    bool skipEmpty = true;  ///< skip empty cells along rays (same sample positions either way)
    MajorantGrid majorants;
    BrickTable bricks;
    /// The grid's world-to-index map (its float inverse matrix and translation), copied here
    /// so that a kernel reads it from its parameters, not from the grid buffer for every ray.
    /// Same arithmetic as NanoVDB's worldToIndexF / worldToIndexDirF.
    float invMat[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    float offset[3] = {0, 0, 0};

    VDBM_HOSTDEV Bounds bounds() const { return worldBox; }
    VDBM_HOSTDEV float maxDensity() const { return maxValue; }

    VDBM_HOSTDEV Vec3 toIndex(Vec3 w) const
    {
        const nanovdb::Vec3f i = nanovdb::matMult(
            invMat, nanovdb::Vec3f(w.x - offset[0], w.y - offset[1], w.z - offset[2]));
        return Vec3(i[0], i[1], i[2]);
    }
    VDBM_HOSTDEV Ray indexRay(const Ray& r) const
    {
        const nanovdb::Vec3f d =
            nanovdb::matMult(invMat, nanovdb::Vec3f(r.dir.x, r.dir.y, r.dir.z));
        return {toIndex(r.origin), Vec3(d[0], d[1], d[2])};
    }
    VDBM_HOSTDEV bool clip(const Ray& r, float tmin, float tmax, Interval& out) const
    {
        return clipRay(indexRay(r), indexBox, tmin, tmax, out);
    }
};

/// The bytes a device holds of a field (march/device_scene.cu uploads them): its majorant
/// cells, and its brick table where it has one, else the tree's buffer, which samples then read.
inline uint64_t deviceBytes(const GridField& f)
{
    const MajorantGrid& m = f.majorants;
    const BrickTable& t = f.bricks;
    uint64_t bytes = m.values ? uint64_t(m.n[0]) * m.n[1] * m.n[2] * sizeof(float) : 0;
    if (!t.cells) return bytes + (f.grid ? f.grid->gridSize() : 0);
    return bytes + uint64_t(t.n[0]) * t.n[1] * t.n[2] * sizeof(int32_t) +
           (uint64_t(t.brickCount) * BrickTable::kVoxels + t.tileCount) * sizeof(float);
}

/// A per-thread view of a GridField: trilinear samples through its brick table (or the tree).
class GridSampler {
public:
    using Leaf = nanovdb::NanoLeaf<float>;

    VDBM_HOSTDEV explicit GridSampler(const GridField& f) : mField(f) {}

    /// Trilinear density at index-space position p: voxels floor(p) and floor(p) + 1, from the
    /// brick of the block holding floor(p), or that block's constant value.
    VDBM_HOSTDEV float atIndex(Vec3 p) const
    {
        const Stencil at = stencil(p);
        const BrickTable& t = mField.bricks;
        float c[8];  // c[k] with k = 4x + 2y + z
        if (t.cells) {
            if (!at.inside) return t.background * mField.scale;
            const int32_t e = t.cells[at.cell];
            if (e < 0) return t.tiles[~e] * mField.scale;
            brickStencil(e, at.voxel, c);
        } else {
            treeStencil(at.x, at.y, at.z, c);
        }
        return trilinear(at, c);
    }

    VDBM_HOSTDEV float operator()(Vec3 world) const { return atIndex(mField.toIndex(world)); }
    VDBM_HOSTDEV bool clip(const Ray& r, float tmin, float tmax, Interval& out) const
    {
        return mField.clip(r, tmin, tmax, out);
    }
    VDBM_HOSTDEV const GridField& field() const { return mField; }

private:
    /// Where a trilinear sample at p reads: its base voxel, the fractions past it, and (with a
    /// brick table) the block entry and the base voxel's index in the block's brick.
    struct Stencil {
        int x, y, z;
        float u, v, w;
        bool inside;  ///< the base voxel's block lies in the table's array
        size_t cell;  ///< that block's entry (valid where inside)
        int voxel;    ///< the base voxel's index in the block's brick
    };
    VDBM_HOSTDEV Stencil stencil(Vec3 p) const
    {
        const float fx = floorf(p.x), fy = floorf(p.y), fz = floorf(p.z);
        Stencil s;
        s.x = int(fx), s.y = int(fy), s.z = int(fz);
        s.u = p.x - fx, s.v = p.y - fy, s.w = p.z - fz;
        const BrickTable& t = mField.bricks;
        const int lx = s.x - t.origin[0], ly = s.y - t.origin[1], lz = s.z - t.origin[2];
        const int bx = lx >> 3, by = ly >> 3, bz = lz >> 3;
        s.inside = unsigned(bx) < unsigned(t.n[0]) && unsigned(by) < unsigned(t.n[1]) &&
                   unsigned(bz) < unsigned(t.n[2]);
        s.cell = s.inside ? t.index(bx, by, bz) : 0;
        constexpr int S = BrickTable::kSide;
        s.voxel = ((lx & 7) * S + (ly & 7)) * S + (lz & 7);
        return s;
    }
    /// The eight voxels of the stencil based at voxel n of brick e.
    VDBM_HOSTDEV void brickStencil(int32_t e, int n, float c[8]) const
    {
        constexpr int S = BrickTable::kSide;
        const float* b = mField.bricks.bricks + size_t(e) * BrickTable::kVoxels;
        c[0] = b[n], c[1] = b[n + 1], c[2] = b[n + S], c[3] = b[n + S + 1];
        c[4] = b[n + S * S], c[5] = b[n + S * S + 1], c[6] = b[n + S * S + S],
        c[7] = b[n + S * S + S + 1];
    }
    VDBM_HOSTDEV float trilinear(const Stencil& s, const float c[8]) const
    {
        const float x00 = c[0] + s.w * (c[1] - c[0]), x01 = c[2] + s.w * (c[3] - c[2]);
        const float x10 = c[4] + s.w * (c[5] - c[4]), x11 = c[6] + s.w * (c[7] - c[6]);
        const float y0 = x00 + s.v * (x01 - x00), y1 = x10 + s.v * (x11 - x10);
        return (y0 + s.u * (y1 - y0)) * mField.scale;
    }

    /// Without a table: the stencil's eight voxels through the tree, one leaf (or tile) probe
    /// per block the stencil touches.
    VDBM_HOSTDEV void treeStencil(int x, int y, int z, float c[8]) const
    {
        const auto& root = mField.grid->tree().root();
        const int cross = ((x & 7) == 7 ? 4 : 0) | ((y & 7) == 7 ? 2 : 0) | ((z & 7) == 7 ? 1 : 0);
        const Leaf* base = root.probeLeaf(nanovdb::Coord(x, y, z));
        for (int k = 0; k < 8; ++k) {
            const nanovdb::Coord q(x + ((k >> 2) & 1), y + ((k >> 1) & 1), z + (k & 1));
            const Leaf* leaf = (k & cross) ? root.probeLeaf(q) : base;
            c[k] = leaf ? leaf->data()->mValues[Leaf::CoordToOffset(q)] : root.getValue(q);
        }
    }

    const GridField& mField;
};

/// A grid sampled along one ray, in index space: the world-to-index map is applied once per
/// ray, and the majorant cell a sample lies in is remembered until the ray leaves it.
class GridRaySampler {
public:
    VDBM_HOSTDEV GridRaySampler(const GridSampler& s, const Ray& world)
        : mS(s), mRay(s.field().indexRay(world))
    {
        for (int a = 0; a < 3; ++a) mInv[a] = mRay.dir[a] != 0.0f ? 1.0f / mRay.dir[a] : 0.0f;
        const MajorantGrid& m = s.field().majorants;
        mCrossings =
            (fabsf(mRay.dir.x) + fabsf(mRay.dir.y) + fabsf(mRay.dir.z)) / float(1 << m.shift);
    }

    VDBM_HOSTDEV float operator()(float t) const { return mS.atIndex(mRay.at(t)); }

    /// The part of this ray with t in [tmin, tmax] inside the grid's index box: a slab test in
    /// float with the ray's own index-space form and inverse direction, for shadow rays, which
    /// start at a sample inside the box. (GridField::clip, for primary rays, works in double:
    /// there t may be large against the box's size, and its length would lose digits.)
    VDBM_HOSTDEV bool clip(float tmin, float tmax, Interval& out) const
    {
        const Bounds& box = mS.field().indexBox;
        float lo = tmin, hi = tmax;
        for (int a = 0; a < 3; ++a) {
            const float o = mRay.origin[a];
            // Parallel to the slab: a zero direction (inverse 0), or one too small for its
            // inverse (inf; 0 * inf would be NaN on the slab's face). Such a ray moves less
            // than 1e-38 per unit t across it.
            if (mInv[a] == 0.0f || !(fabsf(mInv[a]) < kInf)) {
                if (o < box.lo[a] || o > box.hi[a]) return false;
                continue;
            }
            const float t0 = (box.lo[a] - o) * mInv[a], t1 = (box.hi[a] - o) * mInv[a];
            lo = maxf(lo, minf(t0, t1));
            hi = minf(hi, maxf(t0, t1));
        }
        if (!(lo < hi)) return false;
        out = {lo, hi, hi - lo};
        return true;
    }

    /// Whether skipping empty space pays at steps of length dt along this ray. The walk below
    /// visits about dt * crossings majorant cells for each sample it saves (crossings: cell
    /// faces crossed per unit t), and a cell costs about what an empty sample does, so where a
    /// step spans a cell or more every sample is taken instead (same samples either way: only
    /// the empty ones differ; docs/design.md, "Decisions").
    VDBM_HOSTDEV bool skipPays(float dt) const { return dt * mCrossings < 1.0f; }

    /// The t up to which every sample is certainly at most `minDensity`, starting from the
    /// point at t (t itself where that point's cell may hold more): the majorant cells walked
    /// while their bound is that low. Only asked after such a sample.
    VDBM_HOSTDEV float emptyUntil(float t, float minDensity) const
    {
        const GridField& f = mS.field();
        if (!f.skipEmpty || !f.majorants.values || t < mOccupiedUntil) return t;
        MajorantIterator cells = majorants(t);
        float enter = t;
        for (;;) {
            if (cells.bound() > minDensity) {
                if (enter == t) mOccupiedUntil = cells.exit();
                return enter;
            }
            if (!(cells.exit() < kInf)) return kInf;  // nothing more along the ray
            enter = cells.exit();
            cells.advance();
        }
    }

    /// The majorant cells along the ray from t on (MajorantIterator): with skipping off or no
    /// cells, one span of the grid's largest value.
    VDBM_HOSTDEV MajorantIterator majorants(float t) const
    {
        const GridField& f = mS.field();
        if (!f.skipEmpty || !f.majorants.values) return MajorantIterator(f.maxValue);
        return MajorantIterator(f.majorants, f.scale, mRay, mInv, t);
    }

private:
    const GridSampler& mS;
    Ray mRay;
    Vec3 mInv;
    float mCrossings = 0.0f;  ///< majorant cell faces crossed per unit t
    mutable float mOccupiedUntil = -kInf;
};

VDBM_HOSTDEV inline GridRaySampler alongRay(const GridSampler& s, const Ray& r)
{
    return GridRaySampler(s, r);
}

VDBM_HOSTDEV inline GridSampler makeSampler(const GridField& f) { return GridSampler(f); }

}  // namespace vdbm
