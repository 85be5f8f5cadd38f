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

/// Upper bounds of a grid's trilinear density on a dense array of cells, 2^shift voxels on a
/// side (8, the leaf size, or more where the grid is large), in index space. A cell's value is
/// the largest voxel over the cell and one voxel layer beyond its high face on each axis
/// ([lo, lo + 2^shift] inclusive): every trilinear sample at a point in the cell reads only
/// those voxels, so no sample there exceeds it. Outside the array every sample is 0. Values are
/// voxel values, before the field's scale. Built on the host (volume/); valid where `values`
/// is (host or device memory).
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
        const nanovdb::Vec3f i =
            nanovdb::matMult(invMat, nanovdb::Vec3f(w.x - offset[0], w.y - offset[1], w.z - offset[2]));
        return Vec3(i[0], i[1], i[2]);
    }
    VDBM_HOSTDEV Ray indexRay(const Ray& r) const
    {
        const nanovdb::Vec3f d = nanovdb::matMult(invMat, nanovdb::Vec3f(r.dir.x, r.dir.y, r.dir.z));
        return {toIndex(r.origin), Vec3(d[0], d[1], d[2])};
    }
    VDBM_HOSTDEV bool clip(const Ray& r, float tmin, float tmax, Interval& out) const
    {
        return clipRay(indexRay(r), indexBox, tmin, tmax, out);
    }
};

/// A per-thread view of a GridField: trilinear samples through its brick table. K > 1: a ray
/// march reads K samples at a time (atIndices; integrator.h, SampleWindow), so that a lane
/// has K samples' reads in flight rather than one: the lane's reads are a chain of one block
/// entry and then its brick's voxels, twice the memory latency a sample, and the longest
/// warps of a small frame wait on that chain (docs/results/gpu.md, run 17: about 510 ns a
/// sample on an H100).
template <int K>
class BasicGridSampler {
public:
    using Leaf = nanovdb::NanoLeaf<float>;
    static constexpr int kReadAhead = K;

    VDBM_HOSTDEV explicit BasicGridSampler(const GridField& f) : mField(f) {}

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

    /// atIndex at M positions, every block entry read before any brick, and every brick's
    /// eight voxels before any interpolation; the same values as M calls of atIndex.
    template <int M>
    VDBM_HOSTDEV void atIndices(const Vec3 (&p)[M], float (&out)[M]) const
    {
        const BrickTable& t = mField.bricks;
        if (!t.cells) {
            for (int k = 0; k < M; ++k) out[k] = atIndex(p[k]);
            return;
        }
        Stencil at[M];
        int32_t e[M];
        VDBM_UNROLL
        for (int k = 0; k < M; ++k) {
            at[k] = stencil(p[k]);
            e[k] = at[k].inside ? t.cells[at[k].cell] : -1;
        }
        float c[M][8] = {};  // tiles and the outside read none
        VDBM_UNROLL
        for (int k = 0; k < M; ++k)
            if (e[k] >= 0) brickStencil(e[k], at[k].voxel, c[k]);
        VDBM_UNROLL
        for (int k = 0; k < M; ++k) {
            if (!at[k].inside)
                out[k] = t.background * mField.scale;
            else if (e[k] < 0)
                out[k] = t.tiles[~e[k]] * mField.scale;
            else
                out[k] = trilinear(at[k], c[k]);
        }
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

using GridSampler = BasicGridSampler<1>;

/// A grid sampled along one ray, in index space: the world-to-index map is applied once per
/// ray, and the majorant cell a sample lies in is remembered until the ray leaves it.
template <int K>
class GridRaySampler {
public:
    static constexpr int kReadAhead = K;

    VDBM_HOSTDEV GridRaySampler(const BasicGridSampler<K>& s, const Ray& world)
        : mS(s), mRay(s.field().indexRay(world))
    {
        for (int a = 0; a < 3; ++a) mInv[a] = mRay.dir[a] != 0.0f ? 1.0f / mRay.dir[a] : 0.0f;
        const MajorantGrid& m = s.field().majorants;
        mCrossings = (fabsf(mRay.dir.x) + fabsf(mRay.dir.y) + fabsf(mRay.dir.z)) /
                     float(1 << m.shift);
    }

    VDBM_HOSTDEV float operator()(float t) const { return mS.atIndex(mRay.at(t)); }
    /// The densities at K parameters, read together (BasicGridSampler::atIndices).
    VDBM_HOSTDEV void operator()(const float (&t)[K], float (&out)[K]) const
    {
        Vec3 p[K];
        VDBM_UNROLL
        for (int k = 0; k < K; ++k) p[k] = mRay.at(t[k]);
        mS.atIndices(p, out);
    }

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
    /// the empty ones differ). On an H100 10-step shadow rays, about a cell a step, ran
    /// 0.87-0.99x as fast with skipping and 100-step ones 1.2x (docs/results/skipping-gpu-2026-12-15-run5.md).
    VDBM_HOSTDEV bool skipPays(float dt) const { return dt * mCrossings < 1.0f; }

    /// The t up to which every sample is certainly at most `minDensity`, starting from the
    /// point at t (t itself where that point's cell may hold more): a walk through the majorant
    /// cells (Amanatides-Woo) while their bound is that low. Only asked after such a sample.
    /// (Its own walk rather than MajorantWalk: this one runs after every empty sample of a
    /// march, and this lean form measured about 6% faster on the cloud grid.)
    VDBM_HOSTDEV float emptyUntil(float t, float minDensity) const
    {
        const GridField& f = mS.field();
        const MajorantGrid& m = f.majorants;
        if (!f.skipEmpty || !m.values || t < mOccupiedUntil) return t;
        const float threshold = f.scale > 0.0f ? minDensity / f.scale : kInf;
        const Vec3 p = mRay.at(t);
        const float size = float(1 << m.shift), invSize = 1.0f / size;
        int c[3], step[3];
        float next[3], delta[3];
        for (int a = 0; a < 3; ++a) {
            const float local = (p[a] - float(m.origin[a])) * invSize;
            if (!(local >= 0.0f && local < float(m.n[a]))) return t;  // outside: not asked
            c[a] = int(local);
            step[a] = mInv[a] > 0.0f ? 1 : (mInv[a] < 0.0f ? -1 : 0);
            const float face = float(m.origin[a]) + size * float(c[a] + (step[a] > 0 ? 1 : 0));
            next[a] = step[a] != 0 ? t + (face - p[a]) * mInv[a] : kInf;
            delta[a] = step[a] != 0 ? size * fabsf(mInv[a]) : kInf;
        }
        float enter = t;
        for (;;) {
            const int a = next[0] < next[1] ? (next[0] < next[2] ? 0 : 2)
                                            : (next[1] < next[2] ? 1 : 2);
            if (m.at(c[0], c[1], c[2]) > threshold) {
                if (enter == t) mOccupiedUntil = next[a];
                return enter;
            }
            if (step[a] == 0) return kInf;  // a ray that does not move stays in this cell
            enter = next[a];
            c[a] += step[a];
            if (c[a] < 0 || c[a] >= m.n[a]) return kInf;  // left the array: nothing more
            next[a] += delta[a];
        }
    }

    /// The majorant cells along the ray from t on, one at a time (an Amanatides-Woo walk):
    /// density() bounds every sample in the current cell, exit() is the t where the ray leaves
    /// it, advance() steps into the next. A point on a face belongs to the cell the ray enters,
    /// so no cell is empty. Cells outside the array bound 0 (nothing is there); without
    /// majorant cells (or with skipping off) one span of the grid's largest value.
    class MajorantWalk {
    public:
        VDBM_HOSTDEV MajorantWalk(const GridRaySampler& r, float t) : mM(r.mS.field().majorants)
        {
            const GridField& f = r.mS.field();
            mScale = f.scale;
            if (!f.skipEmpty || !mM.values) {
                mConstant = true;
                mDensity = f.maxValue;
                return;
            }
            const Vec3 p = r.mRay.at(t);
            const float size = float(1 << mM.shift), invSize = 1.0f / size;
            for (int a = 0; a < 3; ++a) {
                const float inv = r.mInv[a];
                const float local = (p[a] - float(mM.origin[a])) * invSize;
                // Clamped one cell beyond the array: outside, every cell bounds 0.
                const float cell = clampf(inv < 0.0f ? ceilf(local) - 1.0f : floorf(local), -1.0f,
                                          float(mM.n[a]));
                mCell[a] = int(cell);
                mStep[a] = inv > 0.0f ? 1 : (inv < 0.0f ? -1 : 0);
                const float face = float(mM.origin[a]) + size * (cell + (inv > 0.0f ? 1.0f : 0.0f));
                mNext[a] = inv != 0.0f ? t + (face - p[a]) * inv : kInf;
                mDelta[a] = inv != 0.0f ? size * fabsf(inv) : kInf;
            }
            load();
        }
        VDBM_HOSTDEV float density() const { return mDensity; }
        VDBM_HOSTDEV float exit() const
        {
            return mConstant ? kInf : minf(mNext[0], minf(mNext[1], mNext[2]));
        }
        VDBM_HOSTDEV void advance()
        {
            if (mConstant) return;
            const int a = mNext[0] < mNext[1] ? (mNext[0] < mNext[2] ? 0 : 2)
                                              : (mNext[1] < mNext[2] ? 1 : 2);
            mCell[a] += mStep[a];
            mNext[a] += mDelta[a];
            load();
        }

    private:
        VDBM_HOSTDEV void load()
        {
            bool inside = true;
            for (int a = 0; a < 3; ++a) inside = inside && mCell[a] >= 0 && mCell[a] < mM.n[a];
            mDensity = inside ? mM.at(mCell[0], mCell[1], mCell[2]) * mScale : 0.0f;
        }
        const MajorantGrid& mM;
        float mScale = 1.0f, mDensity = 0.0f;
        bool mConstant = false;
        int mCell[3] = {0, 0, 0}, mStep[3] = {0, 0, 0};
        float mNext[3] = {kInf, kInf, kInf}, mDelta[3] = {kInf, kInf, kInf};
    };
    VDBM_HOSTDEV MajorantWalk majorants(float t) const { return MajorantWalk(*this, t); }

private:
    const BasicGridSampler<K>& mS;
    Ray mRay;
    Vec3 mInv;
    float mCrossings = 0.0f;  ///< majorant cell faces crossed per unit t
    mutable float mOccupiedUntil = -kInf;
};

template <int K>
VDBM_HOSTDEV inline GridRaySampler<K> alongRay(const BasicGridSampler<K>& s, const Ray& r)
{
    return GridRaySampler<K>(s, r);
}

template <int K = 1>
VDBM_HOSTDEV inline BasicGridSampler<K> makeSampler(const GridField& f)
{
    return BasicGridSampler<K>(f);
}

}  // namespace vdbm
