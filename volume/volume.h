// Grid files: OpenVDB .vdb and NanoVDB .nvdb reading, validation, conversion, baking and stats.
// The only part of vdbmarch that includes OpenVDB; everything it returns is NanoVDB.
#pragma once

#include "density/field.h"
#include "density/grid_tables.h"

#include <nanovdb/util/GridHandle.h>
#include <nanovdb/util/HostBuffer.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

namespace vdbm {

/// A grid file that cannot be used; what() is "<file>: <reason>".
class VolumeError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

enum class NanPolicy { Refuse, ReplaceWithZero };

struct LoadOptions {
    std::string gridName;  ///< empty: the first float grid
    NanPolicy nan = NanPolicy::Refuse;
    /// Build the brick table with the grid; without it, addBrickTable builds it where a render
    /// needs it (samples descend the tree until then).
    bool brickTable = true;
};

/// Statistics of one grid in a file.
struct GridInfo {
    std::string name, type, gridClass;
    bool isFloat = false;
    double voxelSize[3] = {0, 0, 0};
    std::string transform;  ///< map type and matrix, as text
    uint64_t activeVoxels = 0;
    int64_t indexMin[3] = {0, 0, 0}, indexMax[3] = {0, 0, 0};
    double worldMin[3] = {0, 0, 0}, worldMax[3] = {0, 0, 0};
    double minValue = 0, maxValue = 0;
    uint64_t memoryBytes = 0;  ///< in memory as NanoVDB (or OpenVDB's estimate for non-float grids)
};

/// Where a grid's load went: wall seconds of each phase (0 where a phase did not run: .nvdb
/// files are not converted) and the bytes of what it built.
struct LoadPhases {
    double validate = 0;  ///< .vdb: the parse in the crash-isolated child; .nvdb: its checksum
    double read = 0;      ///< .vdb: the child's start and its hand-over; .nvdb: the file's read
    double sanitize = 0;  ///< NaN, negative and inactive values, level set to fog (.vdb: child)
    double convert = 0;   ///< OpenVDB to NanoVDB (in the child)
    double tables = 0;    ///< majorant cells and brick table (where built)
    uint64_t fileBytes = 0, gridBytes = 0, majorantBytes = 0, brickBytes = 0;
};

/// A float grid ready to render: a NanoVDB buffer on the host.
struct LoadedGrid {
    std::shared_ptr<void> storage;  ///< the memory the handle's buffer lies in, if not its own
    nanovdb::GridHandle<nanovdb::HostBuffer> handle;
    GridTables tables;  ///< majorant cells and brick table (density/grid_tables.h)
    GridInfo info;
    std::vector<std::string> warnings;  ///< what was changed on load (level set, NaN, negatives)
    LoadPhases phases;
    std::once_flag bricksBuilt;  ///< addBrickTable's
    const nanovdb::FloatGrid* grid() const { return handle.grid<float>(); }
};

/// Builds the grid's brick table where it was loaded without one, once whichever thread asks
/// first; its time and bytes go into the grid's phases. A GridField made before (makeGridField)
/// keeps sampling the tree.
void addBrickTable(LoadedGrid& loaded);

/// A grid file opened to load one or more of its float grids. A .vdb is parsed only in a
/// crash-isolated child, which validates it and converts the grids `wanted` names (an empty
/// name: the first float grid) to NanoVDB in one pass; this process maps what it wrote and
/// parses nothing. A grid loaded that was not wanted takes a child of its own. An .nvdb is
/// read per grid (its reads are cheap and check their own bytes). Throws VolumeError.
class GridFile {
public:
    explicit GridFile(const std::string& path, const std::vector<std::string>& wanted = {""},
                      NanPolicy nan = NanPolicy::Refuse);
    /// The grid `options` name (the first float grid where none), validated and ready to
    /// render; the same grid for the same options.
    std::shared_ptr<LoadedGrid> load(const LoadOptions& options = {}) const;

private:
    std::string mPath;
    bool mVdb = false;
    /// The grids loaded so far (or why not), by the options that asked for them.
    struct Loaded {
        LoadOptions asked;
        std::shared_ptr<LoadedGrid> grid;
        std::string error;
    };
    mutable std::vector<Loaded> mLoaded;
};

/// Reads a float grid from a .vdb or .nvdb file and validates it: GridFile(path).load(options).
/// Throws VolumeError.
std::shared_ptr<LoadedGrid> loadGrid(const std::string& path, const LoadOptions& options = {});

/// A float grid named `name` from a dense array values[x][y][z] (z varying fastest; n[0] x
/// n[1] x n[2] values), voxel (0, 0, 0) centred on `origin`, voxels `voxelSize` world units
/// apart, its non-zero values active: sanitized, converted and tabled as a loaded grid (errors
/// name it "<array>"). Throws VolumeError.
std::shared_ptr<LoadedGrid> gridFromDense(const float* values, const int n[3], double voxelSize,
                                          const double origin[3],
                                          const std::string& name = "density");

/// Every grid in a file, float or not (`vdbmarch info`).
std::vector<GridInfo> describeFile(const std::string& path);

/// Writes a loaded grid to `out` as .nvdb, with full statistics and checksum (rendering needs
/// neither; a file gets both). Writes `out` itself: a caller that wants the file complete or
/// absent writes a temporary and renames it (the CLI: cli/outputs.h).
void writeNanoVdb(LoadedGrid& grid, const std::string& out);

/// .vdb (float grid) to .nvdb: loadGrid, then writeNanoVdb. Returns what was converted.
GridInfo convertToNanoVdb(const std::string& in, const std::string& out,
                          const LoadOptions& options = {});

/// A grid baked beside the density: `name`, valued offset + scale * field(x) where field(x) > 0
/// and inactive (0) elsewhere; e.g. a temperature in kelvin.
struct BakedChannel {
    std::string name;
    FieldLeaf field;
    float scale = 1.0f, offset = 0.0f;
};

/// Voxelizes a procedural density into a VDB fog grid named "density" with the given voxel
/// size (world units), and each channel into a grid of its name over the same voxels, written to
/// `out` (as writeNanoVdb writes). Samples voxel centres; keeps values > 0 active. Returns the
/// density grid's statistics. `progress`, where given, is called with the fraction sampled so
/// far, from the calling thread.
GridInfo bakeToVdb(const DensitySpec& density, double voxelSize, const std::string& out,
                   const std::vector<BakedChannel>& channels = {},
                   const std::function<void(double)>& progress = {});

/// The render-ready field of a loaded grid (host pointers).
GridField makeGridField(const LoadedGrid& grid, float scale, bool skipEmpty);

}  // namespace vdbm
