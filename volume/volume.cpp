#include "volume/volume.h"

#include <openvdb/io/Stream.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/Count.h>
#include <openvdb/tools/Dense.h>
#include <openvdb/tools/LevelSetUtil.h>

#include <nanovdb/util/GridChecksum.h>
#include <nanovdb/util/GridStats.h>
#include <nanovdb/util/GridValidator.h>
#include <nanovdb/util/IO.h>
#include <nanovdb/util/OpenToNanoVDB.h>

#include <tbb/parallel_for.h>

#include "core/isolate.h"

#include <filesystem>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>

namespace vdbm {

namespace {

constexpr double kMaxIndexExtent = double(1 << 24);  // voxels per axis
constexpr double kMaxWorldExtent = 1e12;
constexpr uint32_t kMaxNameBytes = 1u << 20;  // a grid's name in a NanoVDB file

/// `text` fit for one line of a terminal: line breaks and tabs as spaces, runs of them as one;
/// other control bytes and bytes that are not UTF-8 (names and messages read from a corrupt
/// file) as \xNN.
std::string printable(const std::string& text)
{
    std::string out;
    const auto escape = [&](unsigned char u) {
        char hex[8];
        std::snprintf(hex, sizeof hex, "\\x%02x", u);
        out += hex;
    };
    for (size_t i = 0; i < text.size(); ++i) {
        const auto u = static_cast<unsigned char>(text[i]);
        if (u == '\n' || u == '\t' || u == '\r') {
            if (!out.empty() && out.back() != ' ') out += ' ';
        } else if (u < 0x20 || u == 0x7f) {
            escape(u);
        } else if (u < 0x80) {
            out += char(u);
        } else {
            const size_t n = u >= 0xc2 && u <= 0xdf   ? 2
                             : u >= 0xe0 && u <= 0xef ? 3
                             : u >= 0xf0 && u <= 0xf4 ? 4
                                                      : 0;
            bool valid = n > 0 && i + n <= text.size();
            for (size_t k = 1; valid && k < n; ++k)
                valid = (static_cast<unsigned char>(text[i + k]) & 0xc0) == 0x80;
            if (valid) {
                out.append(text, i, n);
                i += n - 1;
            } else {
                escape(u);
            }
        }
    }
    return out;
}

[[noreturn]] void fail(const std::string& path, const std::string& what)
{
    throw VolumeError(printable(path + ": " + what));
}

/// A library's message about a corrupt file, on one line and at most 200 characters.
std::string oneLine(const std::string& message)
{
    const std::string line = printable(message);
    return line.size() <= 200 ? line : line.substr(0, 200) + "...";
}

/// NanoVDB's names of a grid's type and class, for values a corrupt file may hold too
/// (nanovdb::toStr indexes its table with whatever the file says).
std::string typeName(nanovdb::GridType t)
{
    if (uint32_t(t) < uint32_t(nanovdb::GridType::End)) return nanovdb::toStr(t);
    return "unknown type " + std::to_string(uint32_t(t));
}
std::string className(nanovdb::GridClass c)
{
    if (uint32_t(c) < uint32_t(nanovdb::GridClass::End)) return nanovdb::toStr(c);
    return "unknown class " + std::to_string(uint32_t(c));
}

/// NanoVDB's reader's exception, as a reason: its version check's three lines advising to
/// recompile become what they mean for a user.
std::string nanoVdbReason(const std::string& what)
{
    if (what.find("Incompatible file format") != std::string::npos)
        return "a NanoVDB file format version this build does not read (corrupt, or written by "
               "another NanoVDB version)";
    return "corrupt NanoVDB file (" + oneLine(what) + ")";
}

enum class FileKind { OpenVdb, NanoVdb };

FileKind sniff(const std::string& path)
{
    std::error_code ec;
    if (std::filesystem::is_directory(path, ec)) fail(path, "is a folder, not a grid file");
    std::ifstream in(path, std::ios::binary);
    if (!in) fail(path, std::string("cannot open the file: ") + std::strerror(errno));
    unsigned char magic[8] = {};
    in.read(reinterpret_cast<char*>(magic), 8);
    if (in.gcount() < 8) fail(path, "not a VDB or NanoVDB file (too short)");
    uint32_t vdb = 0;
    std::memcpy(&vdb, magic, 4);
    if (vdb == uint32_t(openvdb::OPENVDB_MAGIC)) return FileKind::OpenVdb;
    uint64_t nano = 0;
    std::memcpy(&nano, magic, 8);
    if (nano == NANOVDB_MAGIC_NUMBER) return FileKind::NanoVdb;
    fail(path, "not a VDB or NanoVDB file");
}

void initOpenVdb()
{
    static std::once_flag once;
    std::call_once(once, [] { openvdb::initialize(); });
}

std::string transformText(const openvdb::math::Transform& xform)
{
    std::ostringstream os;
    os << xform.mapType();
    openvdb::math::AffineMap::Ptr affine;
    try {
        affine = xform.baseMap()->getAffineMap();
    } catch (const openvdb::ArithmeticError&) {
        return os.str() + " (singular)";
    }
    if (affine) {
        const openvdb::Mat4d m = affine->getMat4();
        os << " [";
        for (int r = 0; r < 4; ++r)
            for (int c = 0; c < 4; ++c) os << (r || c ? " " : "") << m(r, c);
        os << "]";
    }
    return os.str();
}

/// Transform checks: affine and invertible, with a finite, sane extent.
void checkTransform(const std::string& path, const std::string& name,
                    const openvdb::math::Transform& xform)
{
    if (!xform.isLinear())
        fail(path, "grid '" + name + "' has a non-affine transform (" + xform.mapType() +
                       "); not supported");
    openvdb::Mat4d m;
    try {
        m = xform.baseMap()->getAffineMap()->getMat4();
    } catch (const openvdb::ArithmeticError&) {
        fail(path, "grid '" + name + "' has a zero or non-invertible transform");
    }
    const double det = m.getMat3().det();
    bool finite = true;
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) finite = finite && std::isfinite(m(r, c));
    if (!finite) fail(path, "grid '" + name + "' has a transform with NaN or Inf entries");
    if (!(std::fabs(det) > 1e-300))
        fail(path, "grid '" + name + "' has a zero or non-invertible transform");
}

void fillInfo(GridInfo& info, const openvdb::GridBase& grid)
{
    info.name = grid.getName();
    info.type = grid.valueType();
    info.gridClass = openvdb::GridBase::gridClassToString(grid.getGridClass());
    info.isFloat = grid.isType<openvdb::FloatGrid>();
    const openvdb::Vec3d vs = grid.voxelSize();
    for (int i = 0; i < 3; ++i) info.voxelSize[i] = vs[i];
    info.transform = transformText(grid.constTransform());
    info.activeVoxels = grid.activeVoxelCount();
    const openvdb::CoordBBox bbox = grid.evalActiveVoxelBoundingBox();
    if (!bbox.empty()) {
        const openvdb::BBoxd world = grid.constTransform().indexToWorld(bbox);
        for (int i = 0; i < 3; ++i) {
            info.indexMin[i] = bbox.min()[i];
            info.indexMax[i] = bbox.max()[i];
            info.worldMin[i] = world.min()[i];
            info.worldMax[i] = world.max()[i];
        }
    }
    info.memoryBytes = grid.memUsage();
    if (const auto* f = dynamic_cast<const openvdb::FloatGrid*>(&grid)) {
        if (info.activeVoxels > 0) {
            const auto mm = openvdb::tools::minMax(f->tree());
            info.minValue = mm.min();
            info.maxValue = mm.max();
        }
    }
}

std::string gridList(const openvdb::GridPtrVec& grids)
{
    std::string s;
    for (const auto& g : grids)
        s += (s.empty() ? "" : ", ") + g->getName() + " (" + g->valueType() + ")";
    return s.empty() ? "none" : s;
}

/// Parses a VDB file, in the child of core/isolate.h. OpenVDB trusts the sizes and counts it
/// reads, so a truncated or corrupted file can make it crash, hang or allocate without bound;
/// the child checks that the file parses and was read to its end. Parsing is deterministic, so
/// the parent then reads the same file by the same code path safely. (Sending the grids back
/// re-serialized cost more than parsing twice: 0.2 s of copies for a 2 MB file.)
std::string parseVdbFile(const std::string& path)
{
    initOpenVdb();  // the service was forked before this process registered the grid types
    try {
        const uint64_t fileSize = std::filesystem::file_size(path);
        std::ifstream in(path, std::ios::binary);
        in.exceptions(std::ios::failbit | std::ios::badbit);
        openvdb::io::Stream stream(in, false);
        openvdb::GridPtrVecPtr grids = stream.getGrids();
        const auto pos = in.tellg();
        if (pos < 0 || uint64_t(pos) != fileSize)
            throw std::runtime_error("truncated or corrupt VDB file (read " +
                                     std::to_string(int64_t(pos)) + " of " +
                                     std::to_string(fileSize) + " bytes)");
        return std::string();
    } catch (const std::ios_base::failure&) {
        throw std::runtime_error("truncated or corrupt VDB file (read past its end)");
    } catch (const std::bad_alloc&) {
        throw std::runtime_error("corrupt VDB file (an impossible size was read)");
    } catch (const std::length_error&) {
        throw std::runtime_error("corrupt VDB file (an impossible size was read)");
    } catch (const std::exception& e) {
        const std::string what = e.what();
        if (what.rfind("truncated or corrupt", 0) == 0) throw;
        if (what.find("alloc") != std::string::npos)  // malloc, bad_alloc, Pool alloc
            throw std::runtime_error("corrupt VDB file (an impossible size was read)");
        throw std::runtime_error("corrupt VDB file (" + oneLine(what) + ")");
    }
}
[[maybe_unused]] const bool kVdbReaderKnown = registerIsolatedReader("vdb", parseVdbFile);

void parseInChild(const std::string& path, uint64_t fileSize)
{
    const IsolatedResult r =
        runIsolated("vdb", path, (2ull << 30) + fileSize * 64, unsigned(10 + fileSize / (8 << 20)));
    if (!r.ok) fail(path, r.reason("VDB"));
}

/// Seconds since `start`.
double secondsSince(std::chrono::steady_clock::time_point start)
{
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

openvdb::GridPtrVecPtr readAllGrids(const std::string& path, LoadPhases* phases = nullptr)
{
    initOpenVdb();
    std::error_code ec;
    const uint64_t size = std::filesystem::file_size(path, ec);
    if (ec) fail(path, "cannot open the file: " + ec.message());
    auto start = std::chrono::steady_clock::now();
    parseInChild(path, size);
    if (phases) phases->validate = secondsSince(start);
    start = std::chrono::steady_clock::now();
    try {
        std::ifstream in(path, std::ios::binary);
        in.exceptions(std::ios::failbit | std::ios::badbit);
        openvdb::io::Stream stream(in, false);
        openvdb::GridPtrVecPtr grids = stream.getGrids();
        if (phases) phases->read = secondsSince(start);
        return grids;
    } catch (const std::exception& e) {
        fail(path, std::string("cannot read VDB file: ") + e.what());
    }
}

/// Fixes or refuses NaN/Inf and negative voxel values; zeroes inactive values.
void sanitize(const std::string& path, openvdb::FloatGrid& grid, const LoadOptions& options,
              std::vector<std::string>& warnings)
{
    uint64_t nonFinite = 0, negative = 0;
    openvdb::Coord firstBad;
    for (auto it = grid.tree().beginValueOn(); it; ++it) {
        const float v = *it;
        if (!std::isfinite(v)) {
            if (nonFinite++ == 0) firstBad = it.getCoord();
            if (options.nan == NanPolicy::ReplaceWithZero) it.setValue(0.0f);
        } else if (v < 0.0f) {
            ++negative;
            it.setValue(0.0f);
        }
    }
    if (nonFinite > 0 && options.nan == NanPolicy::Refuse) {
        std::ostringstream os;
        os << "grid '" << grid.getName() << "' has " << nonFinite << " NaN or Inf voxel"
           << (nonFinite > 1 ? "s" : "") << " (first at " << firstBad
           << "); use --nan-to-zero to replace them with 0";
        fail(path, os.str());
    }
    if (nonFinite > 0)
        warnings.push_back(std::to_string(nonFinite) + " NaN or Inf voxels replaced with 0");
    if (negative > 0)
        warnings.push_back(std::to_string(negative) + " negative voxels clamped to 0");
    uint64_t inactive = 0;
    for (auto it = grid.tree().beginValueOff(); it; ++it) {
        if (*it != 0.0f) {
            it.setValue(0.0f);
            ++inactive;
        }
    }
    if (inactive > 0)
        warnings.push_back(std::to_string(inactive) + " inactive non-zero values set to 0");
    if (grid.background() != 0.0f) {
        openvdb::tools::changeBackground(grid.tree(), 0.0f);
        warnings.push_back("background set to 0");
    }
}

void checkExtent(const std::string& path, const GridInfo& info)
{
    for (int i = 0; i < 3; ++i) {
        const double idx = double(info.indexMax[i]) - double(info.indexMin[i]) + 1.0;
        const double world = info.worldMax[i] - info.worldMin[i];
        if (idx > kMaxIndexExtent || !std::isfinite(world) || world > kMaxWorldExtent ||
            std::fabs(info.worldMin[i]) > kMaxWorldExtent ||
            std::fabs(info.worldMax[i]) > kMaxWorldExtent) {
            std::ostringstream os;
            os << "grid '" << info.name << "' has an absurdly large bounding box (" << idx
               << " voxels, " << world << " world units along axis "
               << "xyz"[i] << ")";
            fail(path, os.str());
        }
    }
}

/// One float grid of a parsed .vdb file (the first where options name none), sanitized and
/// converted to NanoVDB; `phases` are the file's validation and read, already spent. The
/// OpenVDB grid is fixed in place (level set to fog, sanitized) the first time; `fixed` keeps
/// what that changed, by grid name, for a grid loaded again.
std::shared_ptr<LoadedGrid> loadOpenVdb(const std::string& path, const openvdb::GridPtrVec& grids,
                                        const LoadPhases& phases, const LoadOptions& options,
                                        std::map<std::string, std::vector<std::string>>& fixed)
{
    openvdb::GridBase::Ptr chosen;
    if (!options.gridName.empty()) {
        for (const auto& g : grids)
            if (g->getName() == options.gridName) chosen = g;
        if (!chosen)
            fail(path, "no grid named '" + options.gridName + "' (grids: " + gridList(grids) + ")");
        if (!chosen->isType<openvdb::FloatGrid>())
            fail(path, "grid '" + options.gridName + "' holds " + chosen->valueType() +
                           " values; expected a float grid");
    } else {
        for (const auto& g : grids)
            if (!chosen && g->isType<openvdb::FloatGrid>()) chosen = g;
        if (!chosen) fail(path, "no float grid (grids: " + gridList(grids) + ")");
    }
    auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>(chosen);
    const std::string name = grid->getName();
    checkTransform(path, name, grid->constTransform());
    auto out = std::make_shared<LoadedGrid>();
    out->phases = phases;
    if (grid->activeVoxelCount() == 0)
        fail(path, "grid '" + name + "' is empty (no active voxels)");
    auto start = std::chrono::steady_clock::now();
    const auto earlier = fixed.find(name);
    if (earlier != fixed.end()) {
        out->warnings = earlier->second;
    } else {
        if (grid->getGridClass() == openvdb::GRID_LEVEL_SET) {
            openvdb::tools::sdfToFogVolume(*grid);
            out->warnings.push_back("level set '" + name + "' converted to a fog volume");
        }
        sanitize(path, *grid, options, out->warnings);
        fixed[name] = out->warnings;
    }
    if (grid->activeVoxelCount() == 0)
        fail(path, "grid '" + name + "' is empty (no active voxels)");
    fillInfo(out->info, *grid);
    checkExtent(path, out->info);
    out->phases.sanitize = secondsSince(start);
    start = std::chrono::steady_clock::now();
    try {
        out->handle = nanovdb::openToNanoVDB(*grid, nanovdb::StatsMode::MinMax,
                                             nanovdb::ChecksumMode::Disable);
    } catch (const std::exception& e) {
        fail(path, std::string("cannot convert grid '") + name + "' to NanoVDB: " + e.what());
    }
    out->phases.convert = secondsSince(start);
    out->info.memoryBytes = out->handle.size();
    return out;
}

/// NanoVDB's reader allocates the sizes a file states before it reads a byte of the grid (a
/// flipped byte asked for 160 GB). Its segment headers are checked first against the file's
/// size: the grids' names, their stored bytes and, uncompressed, their sizes must fit.
void checkNanoVdbLayout(const std::string& path)
{
    std::ifstream in(path, std::ios::binary);
    std::error_code ec;
    const uint64_t size = std::filesystem::file_size(path, ec);
    if (!in || ec) fail(path, "cannot open the file");
    const auto corrupt = [&](const std::string& what) {
        fail(path, "corrupt NanoVDB file (" + what + ")");
    };
    uint64_t at = 0;
    while (at < size) {
        nanovdb::io::Header header;
        if (size - at < sizeof header ||
            !in.read(reinterpret_cast<char*>(&header), sizeof header)) {
            if (at == 0) fail(path, "the file holds no grids (truncated, or only a header)");
            corrupt("a segment header is cut short");
        }
        at += sizeof header;
        if (header.magic != NANOVDB_MAGIC_NUMBER)
            corrupt("a segment does not start with NanoVDB's magic number");
        if (header.gridCount == 0) corrupt("a segment holds no grids");
        const bool stored = header.codec == nanovdb::io::Codec::NONE;
        uint64_t data = 0;
        for (uint16_t i = 0; i < header.gridCount; ++i) {
            nanovdb::io::MetaData meta;
            if (size - at < sizeof meta || !in.read(reinterpret_cast<char*>(&meta), sizeof meta))
                corrupt("a grid's description is cut short");
            at += sizeof meta;
            if (meta.nameSize > size - at) corrupt("a grid's name runs past the end of the file");
            // NanoVDB reads the name as a C string: it must end in its terminating zero.
            if (meta.nameSize == 0 || meta.nameSize > kMaxNameBytes)
                corrupt("a grid's name of " + std::to_string(meta.nameSize) + " bytes");
            std::string name(meta.nameSize, '\0');
            if (!in.read(name.data(), std::streamsize(name.size())) || name.back() != '\0')
                corrupt("a grid's name does not end where its size says");
            at += meta.nameSize;
            // A stored grid takes its size on disk; a compressed one at least 1/1024 of it. Any
            // grid holds at least its header and its tree's (NanoVDB reads them unchecked).
            const bool fits =
                meta.gridSize >= sizeof(nanovdb::GridData) + sizeof(nanovdb::TreeData<>) &&
                (stored ? meta.gridSize <= meta.fileSize : meta.gridSize / 1024 <= meta.fileSize);
            if (!fits || meta.fileSize > size)
                corrupt("grid " + std::to_string(i) + " claims " + std::to_string(meta.gridSize) +
                        " bytes, " + std::to_string(meta.fileSize) + " on disk, in a file of " +
                        std::to_string(size));
            data += meta.fileSize;
        }
        if (data > size - at) corrupt("its grids run past the end of the file");
        at += data;
        in.seekg(std::streamoff(data), std::ios::cur);
    }
}

/// loadNanoVdb of a file whose layout checkNanoVdbLayout passed.
std::shared_ptr<LoadedGrid> loadCheckedNanoVdb(const std::string& path, const LoadOptions& options)
{
    auto out = std::make_shared<LoadedGrid>();
    auto start = std::chrono::steady_clock::now();
    try {
        if (options.gridName.empty()) {
            // The first float grid.
            const auto meta = nanovdb::io::readGridMetaData(path);
            if (meta.empty()) fail(path, "the file holds no grids");
            int64_t index = -1;
            std::string list;
            for (size_t i = 0; i < meta.size(); ++i) {
                list += (list.empty() ? "" : ", ") + meta[i].gridName + " (" +
                        typeName(meta[i].gridType) + ")";
                if (index < 0 && meta[i].gridType == nanovdb::GridType::Float) index = int64_t(i);
            }
            if (index < 0) fail(path, "no float grid (grids: " + list + ")");
            out->handle = nanovdb::io::readGrid(path, uint64_t(index));
        } else {
            if (!nanovdb::io::hasGrid(path, options.gridName))
                fail(path, "no grid named '" + options.gridName + "'");
            out->handle = nanovdb::io::readGrid(path, options.gridName);
        }
    } catch (const VolumeError&) {
        throw;
    } catch (const std::bad_alloc&) {
        fail(path, "corrupt NanoVDB file (an impossible size was read)");
    } catch (const std::length_error&) {
        fail(path, "corrupt NanoVDB file (an impossible size was read)");
    } catch (const std::exception& e) {
        fail(path, nanoVdbReason(e.what()));
    }
    const nanovdb::GridMetaData* meta = out->handle.gridMetaData();
    if (!meta) fail(path, "corrupt NanoVDB file (no grid)");
    nanovdb::FloatGrid* grid = out->handle.grid<float>();
    if (!grid)
        fail(path, std::string("grid '") + meta->shortGridName() + "' holds " +
                       typeName(meta->gridType()) + " values; expected a float grid");
    const std::string name = grid->gridName();
    out->phases.read = secondsSince(start);
    start = std::chrono::steady_clock::now();
    if (!nanovdb::isValid(*grid, true, false))
        fail(path, "grid '" + name + "' is corrupt (NanoVDB validation or checksum failed)");
    out->phases.validate = secondsSince(start);
    start = std::chrono::steady_clock::now();
    if (grid->activeVoxelCount() == 0)
        fail(path, "grid '" + name + "' is empty (no active voxels)");
    const nanovdb::Map& map = grid->map();
    double det = 0.0;
    {
        const double* m = map.mMatD;
        det = m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) +
              m[2] * (m[3] * m[7] - m[4] * m[6]);
    }
    if (!(std::fabs(det) > 1e-300) || !std::isfinite(det))
        fail(path, "grid '" + name + "' has a zero or non-invertible transform");
    // NaN, Inf and negative voxels, in the leaves (tiles carry no such values in a valid fog grid).
    uint64_t nonFinite = 0, negative = 0;
    auto* leaf = grid->tree().getFirstNode<0>();
    for (uint32_t l = 0; l < grid->tree().nodeCount(0); ++l, ++leaf) {
        for (uint32_t i = 0; i < 512; ++i) {
            if (!leaf->isActive(i)) continue;
            const float v = leaf->getValue(i);
            if (!std::isfinite(v)) {
                ++nonFinite;
                if (options.nan == NanPolicy::ReplaceWithZero) leaf->setValueOnly(i, 0.0f);
            } else if (v < 0.0f) {
                ++negative;
                leaf->setValueOnly(i, 0.0f);
            }
        }
    }
    if (nonFinite > 0 && options.nan == NanPolicy::Refuse)
        fail(path, "grid '" + name + "' has " + std::to_string(nonFinite) +
                       " NaN or Inf voxels; use --nan-to-zero to replace them with 0");
    if (nonFinite > 0)
        out->warnings.push_back(std::to_string(nonFinite) + " NaN or Inf voxels replaced with 0");
    if (negative > 0)
        out->warnings.push_back(std::to_string(negative) + " negative voxels clamped to 0");
    if (nonFinite > 0 || negative > 0) {
        nanovdb::gridStats(*grid, nanovdb::StatsMode::All);
        nanovdb::updateChecksum(*grid, nanovdb::ChecksumMode::Full);
    }
    out->phases.sanitize = secondsSince(start);
    GridInfo& info = out->info;
    info.name = name;
    info.type = "float";
    info.gridClass = className(grid->gridClass());
    info.isFloat = true;
    const nanovdb::Vec3R vs = grid->voxelSize();
    for (int i = 0; i < 3; ++i) info.voxelSize[i] = vs[i];
    info.transform = "affine";
    info.activeVoxels = grid->activeVoxelCount();
    const auto ib = grid->indexBBox();
    const auto wb = grid->worldBBox();
    for (int i = 0; i < 3; ++i) {
        info.indexMin[i] = ib.min()[i];
        info.indexMax[i] = ib.max()[i];
        info.worldMin[i] = wb.min()[i];
        info.worldMax[i] = wb.max()[i];
    }
    info.minValue = grid->tree().root().minimum();
    info.maxValue = grid->tree().root().maximum();
    info.memoryBytes = out->handle.size();
    checkExtent(path, info);
    return out;
}

std::shared_ptr<LoadedGrid> loadNanoVdb(const std::string& path, const LoadOptions& options)
{
    checkNanoVdbLayout(path);
    return loadCheckedNanoVdb(path, options);
}

/// A loaded grid's majorant cells and brick table, and what they took.
void buildTables(LoadedGrid& loaded)
{
    LoadPhases& p = loaded.phases;
    const auto start = std::chrono::steady_clock::now();
    buildGridTables(*loaded.grid(), loaded.tables);
    p.tables = secondsSince(start);
    const GridTables& t = loaded.tables;
    p.gridBytes = loaded.handle.size();
    p.majorantBytes = t.majorantValues.size() * sizeof(float);
    p.brickBytes = t.brickCells.size() * sizeof(int32_t) + t.brickValues.size() * sizeof(float) +
                   t.tileValues.size() * sizeof(float);
}

}  // namespace

/// A .vdb file's grids, parsed once (GridFile).
struct GridFile::Parsed {
    openvdb::GridPtrVecPtr grids;
    LoadPhases phases;                                      ///< validation and read
    std::map<std::string, std::vector<std::string>> fixed;  ///< what loading changed, by grid
};

GridFile::GridFile(const std::string& path) : mPath(path)
{
    try {
        if (sniff(path) != FileKind::OpenVdb) return;
        mParsed = std::make_shared<Parsed>();
        mParsed->grids = readAllGrids(path, &mParsed->phases);
        if (mParsed->grids->empty()) fail(path, "the file holds no grids");
    } catch (const VolumeError&) {
        throw;
    } catch (const std::exception& e) {
        fail(path, e.what());
    }
}

std::shared_ptr<LoadedGrid> GridFile::load(const LoadOptions& options) const
{
    const std::string& path = mPath;
    try {
        auto loaded =
            mParsed ? loadOpenVdb(path, *mParsed->grids, mParsed->phases, options, mParsed->fixed)
                    : loadNanoVdb(path, options);
        std::error_code ec;
        loaded->phases.fileBytes = std::filesystem::file_size(path, ec);
        buildTables(*loaded);
        return loaded;
    } catch (const VolumeError&) {
        throw;
    } catch (const std::exception& e) {
        fail(path, e.what());
    }
}

std::shared_ptr<LoadedGrid> loadGrid(const std::string& path, const LoadOptions& options)
{
    return GridFile(path).load(options);
}

std::shared_ptr<LoadedGrid> gridFromDense(const float* values, const int n[3], double voxelSize,
                                          const double origin[3], const std::string& name)
{
    const std::string what = "<array>";
    if (!(n[0] > 0 && n[1] > 0 && n[2] > 0)) fail(what, "the array holds no voxels");
    if (!(voxelSize > 0.0 && voxelSize < kMaxWorldExtent) || !std::isfinite(origin[0]) ||
        !std::isfinite(origin[1]) || !std::isfinite(origin[2]))
        fail(what, "the voxel size must be > 0 and the origin finite");
    try {
        initOpenVdb();
        auto grid = openvdb::FloatGrid::create(0.0f);
        grid->setName(name);
        grid->setGridClass(openvdb::GRID_FOG_VOLUME);
        grid->setTransform(openvdb::math::Transform::createLinearTransform(voxelSize));
        grid->transform().postTranslate(openvdb::Vec3d(origin[0], origin[1], origin[2]));
        // C order [x][y][z]: z varies fastest, as OpenVDB's LayoutZYX.
        const openvdb::CoordBBox box(openvdb::Coord(0),
                                     openvdb::Coord(n[0] - 1, n[1] - 1, n[2] - 1));
        const openvdb::tools::Dense<const float, openvdb::tools::LayoutZYX> dense(box, values);
        openvdb::tools::copyFromDense(dense, *grid, 0.0f);
        std::map<std::string, std::vector<std::string>> fixed;
        LoadOptions options;
        options.gridName = name;
        auto loaded = loadOpenVdb(what, openvdb::GridPtrVec{grid}, LoadPhases{}, options, fixed);
        buildTables(*loaded);
        return loaded;
    } catch (const VolumeError&) {
        throw;
    } catch (const std::exception& e) {
        fail(what, e.what());
    }
}

std::vector<GridInfo> describeFile(const std::string& path)
{
    std::vector<GridInfo> out;
    if (sniff(path) == FileKind::NanoVdb) {
        checkNanoVdbLayout(path);
        std::vector<nanovdb::io::GridMetaData> meta;
        try {
            meta = nanovdb::io::readGridMetaData(path);
        } catch (const std::exception& e) {
            fail(path, nanoVdbReason(e.what()));
        }
        if (meta.empty()) fail(path, "the file holds no grids (truncated, or only a header)");
        for (const auto& m : meta) {
            if (m.gridType == nanovdb::GridType::Float) {
                LoadOptions o;
                o.gridName = m.gridName;
                o.nan = NanPolicy::ReplaceWithZero;
                out.push_back(loadCheckedNanoVdb(path, o)->info);
                continue;
            }
            GridInfo info;
            info.name = m.gridName;
            info.type = typeName(m.gridType);
            info.gridClass = className(m.gridClass);
            info.activeVoxels = m.voxelCount;
            for (int i = 0; i < 3; ++i) {
                info.indexMin[i] = m.indexBBox.min()[i];
                info.indexMax[i] = m.indexBBox.max()[i];
                info.worldMin[i] = m.worldBBox.min()[i];
                info.worldMax[i] = m.worldBBox.max()[i];
                info.voxelSize[i] = m.voxelSize[i];
            }
            info.memoryBytes = m.gridSize;
            out.push_back(info);
        }
        return out;
    }
    const openvdb::GridPtrVecPtr grids = readAllGrids(path);
    if (grids->empty()) fail(path, "the file holds no grids");
    for (const auto& g : *grids) {
        GridInfo info;
        fillInfo(info, *g);
        out.push_back(info);
    }
    return out;
}

void writeNanoVdb(LoadedGrid& grid, const std::string& out)
{
    // Rendering needs only min/max node statistics and no checksum; a file gets both in full.
    if (nanovdb::FloatGrid* g = grid.handle.grid<float>()) {
        nanovdb::gridStats(*g, nanovdb::StatsMode::All);
        nanovdb::updateChecksum(*g, nanovdb::ChecksumMode::Full);
    }
    try {
        nanovdb::io::writeGrid(out, grid.handle, nanovdb::io::Codec::NONE);
    } catch (const std::exception& e) {
        std::remove(out.c_str());
        fail(out, std::string("cannot write: ") + e.what());
    }
}

GridInfo convertToNanoVdb(const std::string& in, const std::string& out, const LoadOptions& options)
{
    const auto grid = loadGrid(in, options);
    writeNanoVdb(*grid, out);
    return grid->info;
}

GridInfo bakeToVdb(const DensitySpec& density, double voxelSize, const std::string& out,
                   const std::vector<BakedChannel>& channels,
                   const std::function<void(double)>& progress)
{
    if (!(voxelSize > 0.0) || !std::isfinite(voxelSize)) fail(out, "voxel size must be > 0");
    if (density.hasGrid) fail(out, "bake takes a procedural density, not a grid");
    const Bounds b = dispatchField(density, [](const auto& f) { return f.bounds(); });
    openvdb::Coord lo, hi;
    double count = 1.0, lows[3], highs[3];
    for (int i = 0; i < 3; ++i) {
        lows[i] = std::floor(b.lo[i] / voxelSize) - 1.0;
        highs[i] = std::ceil(b.hi[i] / voxelSize) + 1.0;
        count *= highs[i] - lows[i] + 1.0;
    }
    // 2^36 samples: over an hour of the costliest field on a few cores.
    if (!(count <= double(uint64_t(1) << 36))) {
        char what[160];
        std::snprintf(what, sizeof what,
                      "the field's bounds hold %.3g voxels at voxel size %g (at most 2^36)", count,
                      voxelSize);
        fail(out, what);
    }
    for (int i = 0; i < 3; ++i) {
        if (!(std::fabs(lows[i]) < 1e9 && std::fabs(highs[i]) < 1e9))
            fail(out, "the field lies too far from the origin for voxel size " +
                          std::to_string(voxelSize) + " (index coordinates past 1e9)");
        lo[i] = int(lows[i]), hi[i] = int(highs[i]);
    }
    initOpenVdb();
    // The voxel centres of the density's box, sampled by `value` (on every core) one slab of
    // leaf-aligned x planes at a time, so that memory holds a slab, not the box; values > 0 are
    // kept as active voxels of a fog grid named `name`.
    const double planes = double(hi.x() - lo.x() + 1) * double(1 + channels.size());
    double planesDone = 0.0;
    const auto voxelize = [&](const char* name, const auto& value) {
        auto grid = openvdb::FloatGrid::create(0.0f);
        constexpr int kSlab = 8;  // x planes of one leaf
        for (int x0 = lo.x() & ~(kSlab - 1); x0 <= hi.x(); x0 += kSlab) {
            const int first = std::max(x0, lo.x()), last = std::min(x0 + kSlab - 1, hi.x());
            const openvdb::CoordBBox slab(openvdb::Coord(first, lo.y(), lo.z()),
                                          openvdb::Coord(last, hi.y(), hi.z()));
            openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ> dense(slab, 0.0f);
            tbb::parallel_for(lo.y(), hi.y() + 1, [&](int y) {
                for (int x = first; x <= last; ++x)
                    for (int z = lo.z(); z <= hi.z(); ++z) {
                        const Vec3 p{float(x * voxelSize), float(y * voxelSize),
                                     float(z * voxelSize)};
                        dense.setValue(openvdb::Coord(x, y, z), value(p));
                    }
            });
            openvdb::tools::copyFromDense(dense, *grid, 0.0f);
            planesDone += double(last - first + 1);
            if (progress) progress(planesDone / planes);
        }
        grid->setTransform(openvdb::math::Transform::createLinearTransform(voxelSize));
        grid->setName(name);
        grid->setGridClass(openvdb::GRID_FOG_VOLUME);
        return grid;
    };
    const openvdb::FloatGrid::Ptr grid = dispatchField(density, [&](const auto& field) {
        return voxelize("density", [&](Vec3 p) { return makeSampler(field)(p); });
    });
    if (grid->activeVoxelCount() == 0)
        fail(out, "the baked grid is empty (voxel size too large for the field?)");
    openvdb::GridPtrVec grids{grid};
    for (const BakedChannel& c : channels)
        grids.push_back(voxelize(c.name.c_str(), [&](Vec3 p) {
            const float f = c.field(p);
            return f > 0.0f ? c.offset + c.scale * f : 0.0f;
        }));
    try {
        openvdb::io::File file(out);
        file.write(grids);
        file.close();
    } catch (const std::exception& e) {
        std::remove(out.c_str());
        fail(out, std::string("cannot write: ") + e.what());
    }
    GridInfo info;
    fillInfo(info, *grid);
    return info;
}

GridField makeGridField(const LoadedGrid& loaded, float scale, bool skipEmpty)
{
    GridField f;
    f.grid = loaded.grid();
    f.scale = scale;
    f.skipEmpty = skipEmpty;
    f.maxValue = float(f.grid->tree().root().maximum()) * scale;
    f.majorants = loaded.tables.majorants;
    f.bricks = loaded.tables.bricks;
    const nanovdb::Map& map = f.grid->map();
    std::copy(map.mInvMatF, map.mInvMatF + 9, f.invMat);
    std::copy(map.mVecF, map.mVecF + 3, f.offset);
    const auto ib = f.grid->indexBBox();
    f.indexBox =
        Bounds{Vec3(float(ib.min()[0] - 1), float(ib.min()[1] - 1), float(ib.min()[2] - 1)),
               Vec3(float(ib.max()[0] + 1), float(ib.max()[1] + 1), float(ib.max()[2] + 1))};
    for (int c = 0; c < 8; ++c) {
        const nanovdb::Vec3f q((c & 1) ? f.indexBox.hi.x : f.indexBox.lo.x,
                               (c & 2) ? f.indexBox.hi.y : f.indexBox.lo.y,
                               (c & 4) ? f.indexBox.hi.z : f.indexBox.lo.z);
        const nanovdb::Vec3f w = f.grid->indexToWorldF(q);
        f.worldBox = f.worldBox.merged(Bounds{Vec3(w[0], w[1], w[2]), Vec3(w[0], w[1], w[2])});
    }
    return f;
}

}  // namespace vdbm
