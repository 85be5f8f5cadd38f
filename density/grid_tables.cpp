// Building a grid's majorant cells and brick table (grid_tables.h).
#include "density/grid_tables.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cstring>
#include <map>

namespace vdbm {

namespace {

/// A box of majorant cells, lo..hi inclusive on each axis.
struct CellRange {
    int lo[3], hi[3];
};

/// The majorant cells whose samples can read a voxel in [lo, lo + dim): cells containing
/// lo - 1 .. lo + dim - 1 on each axis (a cell reads one voxel layer beyond its high face).
CellRange cellsReading(const MajorantGrid& m, const nanovdb::Coord& lo, int dim)
{
    CellRange r;
    for (int a = 0; a < 3; ++a) {
        r.lo[a] = std::max(0, (lo[a] - 1 - m.origin[a]) >> m.shift);
        r.hi[a] = std::min(m.n[a] - 1, (lo[a] + dim - 1 - m.origin[a]) >> m.shift);
    }
    return r;
}

/// Raises every cell of r to at least v.
void raise(const MajorantGrid& m, LargeVector<float>& values, const CellRange& r, float v)
{
    for (int x = r.lo[0]; x <= r.hi[0]; ++x)
        for (int y = r.lo[1]; y <= r.hi[1]; ++y)
            for (int z = r.lo[2]; z <= r.hi[2]; ++z) {
                float& cell = values[m.index(x, y, z)];
                cell = std::max(cell, v);
            }
}

/// Tiles of value > 0 in the internal nodes of level L raise the cells reading them.
template <int L>
void raiseTiles(const nanovdb::FloatGrid& grid, const MajorantGrid& m, LargeVector<float>& values)
{
    using Node = typename nanovdb::NodeTrait<const nanovdb::NanoRoot<float>, L>::type;
    const Node* node = grid.tree().template getFirstNode<L>();
    for (uint32_t i = 0; i < grid.tree().nodeCount(L); ++i, ++node) {
        for (uint32_t n = 0; n < Node::SIZE; ++n) {
            if (node->childMask().isOn(n)) continue;
            const float v = node->data()->getValue(n);
            if (v > 0.0f)
                raise(m, values,
                      cellsReading(m, node->offsetToGlobalCoord(n), int(Node::ChildNodeType::DIM)),
                      v);
        }
    }
}

}  // namespace

void buildMajorantCells(const nanovdb::FloatGrid& grid, GridTables& out)
{
    const auto ib = grid.indexBBox();
    MajorantGrid& m = out.majorants;
    for (m.shift = 3;; ++m.shift) {
        size_t cells = 1;
        for (int a = 0; a < 3; ++a) {
            // Rounded down to a cell corner: >> floors negative values too (C++17 leaves
            // left-shifting them undefined, so the corner is multiplied back).
            m.origin[a] = ((ib.min()[a] - 1) >> m.shift) * (int32_t(1) << m.shift);
            m.n[a] = ((ib.max()[a] + 1 - m.origin[a]) >> m.shift) + 1;
            cells *= size_t(m.n[a]);
        }
        if (cells <= (size_t(1) << 24) || m.shift >= 20) break;
    }
    LargeVector<float>& values = out.majorantValues;
    values.assign(size_t(m.n[0]) * m.n[1] * m.n[2], 0.0f);
    // Leaves: every value, active or not (trilinear samples read both), raises the leaf's own
    // cell; one on a low face (local coordinate 0) also raises the cells below that face. Cells
    // are 8 voxels or more and leaves start on a multiple of 8, so the voxels on one set of low
    // faces (x, y, z, x and y, ...) are read by the same cells: per leaf, the largest value on
    // each set (in parallel), then one raise per set.
    const auto* leaves = grid.tree().getFirstNode<0>();
    const uint32_t leafCount = grid.tree().nodeCount(0);
    LargeVector<std::array<float, 8>> largest(leafCount);  // [4 x face | 2 y face | 1 z face]
    tbb::parallel_for(uint32_t(0), leafCount, [&](uint32_t l) {
        const float* v = leaves[l].data()->mValues;
        std::array<float, 8> top{};
        for (int i = 0; i < 8; ++i)
            for (int j = 0; j < 8; ++j) {  // a row along z: z = 0 on the low z face
                const float* row = v + (i << 6) + (j << 3);
                const int faces = (i == 0 ? 4 : 0) | (j == 0 ? 2 : 0);
                float rest = row[1];
                for (int k = 2; k < 8; ++k) rest = std::max(rest, row[k]);
                top[faces | 1] = std::max(top[faces | 1], row[0]);
                top[faces] = std::max(top[faces], rest);
            }
        largest[l] = top;
    });
    for (uint32_t l = 0; l < leafCount; ++l) {
        const nanovdb::Coord o = leaves[l].origin();
        const std::array<float, 8>& top = largest[l];
        raise(m, values, cellsReading(m, o + nanovdb::Coord(1), 7),
              *std::max_element(top.begin(), top.end()));
        for (int faces = 1; faces < 8; ++faces)
            if (top[faces] > 0.0f)
                raise(m, values,
                      cellsReading(m,
                                   o + nanovdb::Coord(faces & 4 ? 0 : 1, faces & 2 ? 0 : 1,
                                                      faces & 1 ? 0 : 1),
                                   1),
                      top[faces]);
    }
    raiseTiles<1>(grid, m, values);
    raiseTiles<2>(grid, m, values);
    const auto& root = grid.tree().root();
    for (uint32_t i = 0; i < root.tileCount(); ++i) {
        const auto* tile = root.data()->tile(i);
        if (!tile->isChild() && tile->value > 0.0f)
            raise(m, values, cellsReading(m, tile->origin(), int(nanovdb::NanoUpper<float>::DIM)),
                  tile->value);
    }
    m.values = values.data();
}

/// The brick table covers the grid's index box. 4 GiB of bricks is about 1.5 M of them: a grid
/// of some 1.5 GiB of leaves. Bricks hold 729 of a block's 512 voxels' worth, and blocks below
/// leaves' faces get bricks too: the cloud grid's 1557 leaves (3.0 MiB of values) take 2375
/// bricks (6.6 MiB).
void buildBrickTable(const nanovdb::FloatGrid& grid, GridTables& out)
{
    const auto ib = grid.indexBBox();
    BrickTable& t = out.bricks;
    size_t count = 1;
    for (int a = 0; a < 3; ++a) {
        // One block below the trilinear support (so a stencil based outside the array reads
        // only the background) to one voxel above it.
        t.origin[a] = (((ib.min()[a] - 1) >> 3) - 1) * 8;
        t.n[a] = ((ib.max()[a] + 1 - t.origin[a]) >> 3) + 1;
        count *= size_t(t.n[a]);
    }
    t.background = grid.tree().background();
    if (count > (size_t(1) << 26)) return;
    // Each block's leaf, or ~k for the value tiles[k] that fills a block without one.
    LargeVector<int32_t> leafOf(count, -1);
    const auto* leaves = grid.tree().getFirstNode<0>();
    for (uint32_t l = 0; l < grid.tree().nodeCount(0); ++l) {
        const nanovdb::Coord o = leaves[l].origin();
        const int bx = (o[0] - t.origin[0]) >> 3, by = (o[1] - t.origin[1]) >> 3,
                  bz = (o[2] - t.origin[2]) >> 3;
        if (bx >= 0 && bx < t.n[0] && by >= 0 && by < t.n[1] && bz >= 0 && bz < t.n[2])
            leafOf[t.index(bx, by, bz)] = int32_t(l);
    }
    LargeVector<float>& tiles = out.tileValues;
    std::map<uint32_t, int32_t> number;  // by the value's bits
    const auto numberOf = [&](float v) {
        uint32_t bits;
        std::memcpy(&bits, &v, sizeof bits);
        const auto found = number.emplace(bits, int32_t(tiles.size()));
        if (found.second) tiles.push_back(v);
        return found.first->second;
    };
    const int32_t backgroundTile = ~numberOf(t.background);
    {
        auto acc = grid.getAccessor();
        for (int x = 0; x < t.n[0]; ++x)
            for (int y = 0; y < t.n[1]; ++y)
                for (int z = 0; z < t.n[2]; ++z) {
                    int32_t& cell = leafOf[t.index(x, y, z)];
                    if (cell < 0)
                        cell = ~numberOf(acc.getValue(nanovdb::Coord(
                            t.origin[0] + 8 * x, t.origin[1] + 8 * y, t.origin[2] + 8 * z)));
                }
    }
    // A block needs a brick unless it and its seven high neighbours (whose first voxel layers
    // its stencils read) are filled with one value; past the array that value is the background.
    const auto entry = [&](int x, int y, int z) {
        return x < t.n[0] && y < t.n[1] && z < t.n[2] ? leafOf[t.index(x, y, z)] : backgroundTile;
    };
    LargeVector<int32_t>& cells = out.brickCells;
    cells.assign(count, 0);
    std::vector<size_t> brickBlocks;  // the blocks with bricks, in brick order
    for (int x = 0; x < t.n[0]; ++x)
        for (int y = 0; y < t.n[1]; ++y)
            for (int z = 0; z < t.n[2]; ++z) {
                const int32_t own = entry(x, y, z);
                bool constant = own < 0;
                for (int k = 1; k < 8 && constant; ++k)
                    constant = entry(x + (k >> 2), y + ((k >> 1) & 1), z + (k & 1)) == own;
                const size_t i = t.index(x, y, z);
                if (constant) {
                    cells[i] = own;
                } else {
                    cells[i] = int32_t(brickBlocks.size());
                    brickBlocks.push_back(i);
                }
            }
    constexpr int S = BrickTable::kSide;
    if (brickBlocks.size() * BrickTable::kVoxels > (size_t(1) << 30)) {  // over 4 GiB: the tree
        cells.clear();
        tiles.clear();
        return;
    }
    LargeVector<float>& bricks = out.brickValues;
    bricks.resize(brickBlocks.size() * BrickTable::kVoxels);
    tbb::parallel_for(size_t(0), brickBlocks.size(), [&](size_t k) {
        const size_t i = brickBlocks[k];
        const int bz = int(i % size_t(t.n[2])), by = int(i / size_t(t.n[2]) % size_t(t.n[1])),
                  bx = int(i / (size_t(t.n[2]) * size_t(t.n[1])));
        // The block's entry and its seven high neighbours': voxel (x, y, z) of the brick lies
        // in neighbour (x >> 3, y >> 3, z >> 3).
        int32_t source[8];
        for (int n = 0; n < 8; ++n)
            source[n] = entry(bx + (n >> 2), by + ((n >> 1) & 1), bz + (n & 1));
        float* out = &bricks[k * BrickTable::kVoxels];
        for (int x = 0; x < S; ++x)
            for (int y = 0; y < S; ++y)
                for (int z = 0; z < S; ++z) {
                    const int32_t e = source[((x >> 3) << 2) | ((y >> 3) << 1) | (z >> 3)];
                    *out++ =
                        e >= 0
                            ? leaves[e].data()->mValues[((x & 7) << 6) | ((y & 7) << 3) | (z & 7)]
                            : tiles[~e];
                }
    });
    t.cells = cells.data();
    t.bricks = bricks.data();
    t.tiles = tiles.data();
    t.brickCount = uint32_t(brickBlocks.size());
    t.tileCount = uint32_t(tiles.size());
}

}  // namespace vdbm
