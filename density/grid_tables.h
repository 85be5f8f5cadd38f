// The tables a grid is rendered through, built once on the host from its NanoVDB tree: the
// majorant cells (density/majorant.h) and the brick table (density/grid.h).
#pragma once

#include "core/huge_pages.h"
#include "density/grid.h"

#include <cstdint>

namespace vdbm {

/// A grid's majorant cells and brick table, with the arrays they point into (so it is not
/// copied: the views would point into the original).
struct GridTables {
    MajorantGrid majorants;  ///< points into majorantValues
    BrickTable bricks;       ///< points into brickCells, brickValues, tileValues (no cells: none)
    // On huge pages: the bricks are 1.6 times the grid, and a fresh 4 KiB page costs a fault.
    LargeVector<float> majorantValues;
    LargeVector<int32_t> brickCells;
    LargeVector<float> brickValues;
    LargeVector<float> tileValues;

    GridTables() = default;
    GridTables(const GridTables&) = delete;
    GridTables& operator=(const GridTables&) = delete;
};

/// Majorant cells of 8 voxels, or of 16, 32, ... where more than 2^24 cells (64 MiB) would be
/// needed. Into `out`, newly made.
void buildMajorantCells(const nanovdb::FloatGrid& grid, GridTables& out);

/// The brick table, unless it would need more than 2^26 blocks (256 MiB) or its bricks more
/// than 4 GiB, where samples descend the tree instead. Into `out`, newly made.
void buildBrickTable(const nanovdb::FloatGrid& grid, GridTables& out);

}  // namespace vdbm
