#include "volume/volume.h"

#include <openvdb/io/Stream.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/Count.h>
#include <openvdb/tools/Dense.h>
#include <openvdb/tools/LevelSetUtil.h>
#include <openvdb/tools/Prune.h>
#include <openvdb/tree/LeafManager.h>

#include <nanovdb/util/GridChecksum.h>
#include <nanovdb/util/GridStats.h>
#include <nanovdb/util/GridValidator.h>
#include <nanovdb/util/IO.h>
#include <nanovdb/util/OpenToNanoVDB.h>

#include <tbb/parallel_for.h>
#include <zlib.h>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include "core/huge_pages.h"
#include "core/isolate.h"

#include <filesystem>

#include <algorithm>
#include <atomic>
#include <cfloat>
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

/// A grid's name, type, class, voxel size, transform, active voxels and bounding boxes and, with
/// `values`, its memory and the range of its active values.
void fillInfo(GridInfo& info, const openvdb::GridBase& grid, bool values)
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
    if (!values) return;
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

/// A file mapped into memory, read through a stream buffer whose seeks and tells move a pointer:
/// OpenVDB's reader seeks or tells at every node, a system call each on a file stream.
class MappedFile : public std::streambuf {
public:
    explicit MappedFile(const std::string& path)
    {
        const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
        if (fd < 0) throw std::runtime_error(std::string("cannot open: ") + std::strerror(errno));
        struct stat st {};
        if (::fstat(fd, &st) == 0 && st.st_size > 0) {
            mSize = size_t(st.st_size);
            void* p = ::mmap(nullptr, mSize, PROT_READ, MAP_PRIVATE, fd, 0);
            mData = p == MAP_FAILED ? nullptr : static_cast<char*>(p);
        }
        ::close(fd);
        if (!mData && mSize > 0) throw std::runtime_error("cannot map the file");
        if (mData) ::madvise(mData, mSize, MADV_SEQUENTIAL);
        setg(mData, mData, mData + mSize);
    }
    ~MappedFile() override
    {
        if (mData) ::munmap(mData, mSize);
    }
    MappedFile(const MappedFile&) = delete;
    MappedFile& operator=(const MappedFile&) = delete;
    size_t size() const { return mSize; }

protected:
    pos_type seekoff(off_type off, std::ios_base::seekdir dir, std::ios_base::openmode) override
    {
        const off_type from = dir == std::ios_base::beg   ? 0
                              : dir == std::ios_base::cur ? off_type(gptr() - eback())
                                                          : off_type(mSize);
        if (off < -from || off > off_type(mSize) - from) return pos_type(off_type(-1));
        setg(eback(), eback() + from + off, egptr());
        return pos_type(from + off);
    }
    pos_type seekpos(pos_type pos, std::ios_base::openmode which) override
    {
        return seekoff(off_type(pos), std::ios_base::beg, which);
    }

private:
    char* mData = nullptr;
    size_t mSize = 0;
};

/// Parses a VDB file whole, in a child of core/isolate.h. OpenVDB trusts the sizes and counts
/// it reads, so a truncated or corrupted file can make it crash, hang or allocate without
/// bound; the child checks that the file parses and was read to its end.
openvdb::GridPtrVecPtr parseVdbGrids(const std::string& path)
{
    initOpenVdb();  // the service was forked before this process registered the grid types
    try {
        MappedFile file(path);
        const uint64_t fileSize = file.size();
        std::istream in(&file);
        in.exceptions(std::ios::failbit | std::ios::badbit);
        openvdb::io::Stream stream(in, false);
        openvdb::GridPtrVecPtr grids = stream.getGrids();
        const auto pos = in.tellg();
        if (pos < 0 || uint64_t(pos) != fileSize)
            throw std::runtime_error("truncated or corrupt VDB file (read " +
                                     std::to_string(int64_t(pos)) + " of " +
                                     std::to_string(fileSize) + " bytes)");
        return grids;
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

/// A child's time limit for a VDB file: 10 s, and a second per 8 MiB.
unsigned vdbSeconds(uint64_t fileSize) { return unsigned(10 + fileSize / (8 << 20)); }

/// The address space a child may take beyond what it maps at its start: to parse a VDB file,
/// and to parse and convert one (its grids twice over, and TBB's threads).
uint64_t parseRoom(uint64_t fileSize) { return (2ull << 30) + fileSize * 64; }
uint64_t convertRoom(uint64_t fileSize) { return (4ull << 30) + fileSize * 96; }

/// Parses a VDB file in the converting child within a parsing child's room (parseRoom) and
/// gives the child its whole room back after: a corrupt size the parse reads fails at once
/// rather than filling the conversion's room until the time limit (8 s for one 106-byte file).
openvdb::GridPtrVecPtr parseVdbGridsNarrowly(const std::string& path)
{
    struct stat st {};
    struct rlimit whole {};
    if (::stat(path.c_str(), &st) != 0 || ::getrlimit(RLIMIT_AS, &whole) != 0 ||
        whole.rlim_cur == RLIM_INFINITY)
        return parseVdbGrids(path);
    const rlim_t cut = convertRoom(uint64_t(st.st_size)) - parseRoom(uint64_t(st.st_size));
    if (whole.rlim_cur <= cut) return parseVdbGrids(path);
    struct rlimit narrow = whole;
    narrow.rlim_cur = whole.rlim_cur - cut;
    ::setrlimit(RLIMIT_AS, &narrow);
    const struct Restore {
        struct rlimit limit;
        ~Restore() { ::setrlimit(RLIMIT_AS, &limit); }
    } restore{whole};
    return parseVdbGrids(path);
}

/// Seconds since `start`.
double secondsSince(std::chrono::steady_clock::time_point start)
{
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

/// A grid's topology against the statistics its writer stored beside it (OpenVDB's writer adds
/// the active voxel count and bounding box unless told not to): a flipped bit in a node's masks
/// or a lost node parses, but changes them. Grids without them are not checked.
void checkFileStatistics(const std::string& path, const openvdb::GridBase& grid)
{
    const std::string name = printable(grid.getName());
    const auto count =
        grid.getMetadata<openvdb::Int64Metadata>(openvdb::GridBase::META_FILE_VOXEL_COUNT);
    const uint64_t voxels = grid.activeVoxelCount();
    if (count && uint64_t(count->value()) != voxels)
        fail(path, "corrupt VDB file (grid '" + name + "' holds " + std::to_string(voxels) +
                       " active voxels where the file's statistics say " +
                       std::to_string(count->value()) + ")");
    const auto lo = grid.getMetadata<openvdb::Vec3IMetadata>(openvdb::GridBase::META_FILE_BBOX_MIN);
    const auto hi = grid.getMetadata<openvdb::Vec3IMetadata>(openvdb::GridBase::META_FILE_BBOX_MAX);
    if (!lo || !hi || voxels == 0) return;
    const openvdb::CoordBBox box = grid.evalActiveVoxelBoundingBox();
    const openvdb::CoordBBox stated(openvdb::Coord(lo->value()), openvdb::Coord(hi->value()));
    if (box != stated) {
        std::ostringstream os;
        os << "corrupt VDB file (grid '" << name << "' spans " << box.min() << " to " << box.max()
           << " where the file's statistics say " << stated.min() << " to " << stated.max() << ")";
        fail(path, os.str());
    }
}

/// Whether a voxel value needs no fixing: finite and not negative (false for NaN).
bool finiteNonNegative(float v) { return (v >= 0.0f) & (v <= FLT_MAX); }  // no branch: vectorized

/// Fixes or refuses NaN/Inf and negative voxel values; zeroes inactive values. Leaves on every
/// core, then the tiles above them; the first bad value is the first in the tree's order.
void sanitize(const std::string& path, openvdb::FloatGrid& grid, const LoadOptions& options,
              std::vector<std::string>& warnings)
{
    using Tree = openvdb::FloatTree;
    using Leaf = Tree::LeafNodeType;
    const bool replace = options.nan == NanPolicy::ReplaceWithZero;
    std::atomic<uint64_t> nonFinite{0}, negative{0}, inactive{0};
    std::mutex firstMutex;
    size_t firstLeaf = ~size_t(0);
    openvdb::Coord firstBad;
    openvdb::tree::LeafManager<Tree> leaves(grid.tree());
    leaves.foreach ([&](Leaf& leaf, size_t n) {
        // Passed at once where every value is finite and not negative, and every inactive one 0.
        const float* values = leaf.buffer().data();
        const auto& mask = leaf.getValueMask();
        int clean = 1;
        for (openvdb::Index i = 0; i < Leaf::SIZE; ++i) {
            const float v = values[i];
            clean &= int(finiteNonNegative(v)) & int(v == 0.0f || mask.isOn(i));
        }
        if (clean) return;
        uint64_t bad = 0, below = 0, off = 0;
        openvdb::Coord first;
        for (openvdb::Index i = 0; i < Leaf::SIZE; ++i) {
            const float v = leaf.getValue(i);
            if (!leaf.isValueOn(i)) {
                if (v != 0.0f) leaf.setValueOnly(i, 0.0f), ++off;
            } else if (!std::isfinite(v)) {
                if (bad++ == 0) first = leaf.offsetToGlobalCoord(i);
                if (replace) leaf.setValueOnly(i, 0.0f);
            } else if (v < 0.0f) {
                leaf.setValueOnly(i, 0.0f), ++below;
            }
        }
        nonFinite += bad, negative += below, inactive += off;
        if (bad > 0) {
            std::lock_guard<std::mutex> lock(firstMutex);
            if (n < firstLeaf) firstLeaf = n, firstBad = first;
        }
    });
    // Tiles: the values of the nodes above the leaves.
    auto on = grid.tree().beginValueOn();
    on.setMaxDepth(Tree::ValueOnIter::LEAF_DEPTH - 1);
    for (; on; ++on) {
        const float v = *on;
        if (!std::isfinite(v)) {
            if (nonFinite++ == 0) firstBad = on.getCoord();
            if (replace) on.setValue(0.0f);
        } else if (v < 0.0f) {
            ++negative;
            on.setValue(0.0f);
        }
    }
    auto off = grid.tree().beginValueOff();
    off.setMaxDepth(Tree::ValueOffIter::LEAF_DEPTH - 1);
    for (; off; ++off)
        if (*off != 0.0f) off.setValue(0.0f), ++inactive;
    const uint64_t bad = nonFinite, below = negative, offNonZero = inactive;
    if (bad > 0 && !replace) {
        std::ostringstream os;
        os << "grid '" << grid.getName() << "' has " << bad << " NaN or Inf voxel"
           << (bad > 1 ? "s" : "") << " (first at " << firstBad
           << "); use --nan-to-zero to replace them with 0";
        fail(path, os.str());
    }
    if (bad > 0) warnings.push_back(std::to_string(bad) + " NaN or Inf voxels replaced with 0");
    if (below > 0) warnings.push_back(std::to_string(below) + " negative voxels clamped to 0");
    if (offNonZero > 0)
        warnings.push_back(std::to_string(offNonZero) + " inactive non-zero values set to 0");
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
    fillInfo(out->info, *grid, false);  // the values' range and the memory: the NanoVDB grid's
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
    const auto& root = out->handle.grid<float>()->tree().root();  // StatsMode::MinMax's
    out->info.minValue = root.minimum();
    out->info.maxValue = root.maximum();
    return out;
}

// ---- a .vdb read in the child: parsed, checked, sanitized and converted there ----

/// Numbers and length-prefixed strings, as a child's request and answer carry them.
struct Packer {
    std::string bytes;
    void put(uint64_t v) { bytes.append(reinterpret_cast<const char*>(&v), sizeof v); }
    void put(int64_t v) { put(uint64_t(v)); }
    void put(double v) { bytes.append(reinterpret_cast<const char*>(&v), sizeof v); }
    void put(const std::string& s)
    {
        put(uint64_t(s.size()));
        bytes += s;
    }
};
struct Unpacker {
    const std::string& bytes;
    size_t at = 0;
    void take(void* out, size_t n)
    {
        if (n > bytes.size() - at) throw std::runtime_error("a malformed answer from the reader");
        std::memcpy(out, bytes.data() + at, n);
        at += n;
    }
    uint64_t u64()
    {
        uint64_t v;
        take(&v, sizeof v);
        return v;
    }
    double f64()
    {
        double v;
        take(&v, sizeof v);
        return v;
    }
    std::string str()
    {
        const uint64_t n = u64();
        if (n > bytes.size() - at) throw std::runtime_error("a malformed answer from the reader");
        std::string s = bytes.substr(at, n);
        at += n;
        return s;
    }
};

void pack(Packer& p, const GridInfo& info)
{
    for (const std::string* s : {&info.name, &info.type, &info.gridClass, &info.transform})
        p.put(*s);
    p.put(uint64_t(info.isFloat));
    for (int i = 0; i < 3; ++i) {
        p.put(info.voxelSize[i]);
        p.put(info.indexMin[i]);
        p.put(info.indexMax[i]);
        p.put(info.worldMin[i]);
        p.put(info.worldMax[i]);
    }
    p.put(info.activeVoxels);
    p.put(info.minValue);
    p.put(info.maxValue);
    p.put(info.memoryBytes);
}

GridInfo unpackInfo(Unpacker& u)
{
    GridInfo info;
    for (std::string* s : {&info.name, &info.type, &info.gridClass, &info.transform}) *s = u.str();
    info.isFloat = u.u64() != 0;
    for (int i = 0; i < 3; ++i) {
        info.voxelSize[i] = u.f64();
        info.indexMin[i] = int64_t(u.u64());
        info.indexMax[i] = int64_t(u.u64());
        info.worldMin[i] = u.f64();
        info.worldMax[i] = u.f64();
    }
    info.activeVoxels = u.u64();
    info.minValue = u.f64();
    info.maxValue = u.f64();
    info.memoryBytes = u.u64();
    return info;
}

constexpr uint64_t kAnswerAlignment = 4096;  // each grid's buffer starts on a page

/// The child's reader of grids to render: parses the file whole, checks its grids' statistics,
/// and loads the wanted grids as this process would (loadOpenVdb), writing their NanoVDB buffers
/// to the caller's answer file, so that the caller parses nothing. Answers "G" and, per grid,
/// where its buffer lies, its info, warnings and phases, or why the file cannot give it (none
/// of that name, NaN voxels, ...: a VolumeError's message); or "V" and the message of what is
/// wrong with the whole file.
/// Request: the path, the NaN policy, the count of grids and their names.
std::string convertVdbFile(const std::string& request)
{
    Unpacker in{request};
    const std::string path = in.str();
    LoadOptions options;
    options.nan = in.u64() ? NanPolicy::ReplaceWithZero : NanPolicy::Refuse;
    std::vector<std::string> names(in.u64());
    for (std::string& name : names) name = in.str();
    const int file = isolatedAnswerFile();
    if (file < 0) throw std::runtime_error("the reader has no answer file");
    const auto start = std::chrono::steady_clock::now();
    const openvdb::GridPtrVecPtr grids = parseVdbGridsNarrowly(path);
    // The child ends with _exit once it has answered: what it read and converted is kept to
    // that end, not freed node by node first (0.1 s of the hand-over at 238 k leaves).
    static std::vector<std::shared_ptr<const void>> keptToTheEnd;
    keptToTheEnd.push_back(grids);
    Packer out;
    try {
        for (const auto& g : *grids) checkFileStatistics(path, *g);
        if (grids->empty()) fail(path, "the file holds no grids");
        LoadPhases phases;
        phases.validate = secondsSince(start);
        std::map<std::string, std::vector<std::string>> fixed;
        uint64_t end = 0;
        out.put(uint64_t(names.size()));
        for (const std::string& name : names) {
            options.gridName = name;
            std::shared_ptr<LoadedGrid> loaded;
            try {
                loaded = loadOpenVdb(path, *grids, phases, options, fixed);
            } catch (const VolumeError& e) {
                out.put(uint64_t(0));
                out.put(std::string(e.what()));
                continue;
            }
            out.put(uint64_t(1));
            keptToTheEnd.push_back(loaded);
            const uint64_t at = (end + kAnswerAlignment - 1) / kAnswerAlignment * kAnswerAlignment;
            const uint64_t size = loaded->handle.size();
            for (uint64_t done = 0; done < size;) {
                const ssize_t n =
                    ::pwrite(file, loaded->handle.data() + done,
                             size_t(std::min<uint64_t>(size - done, 1u << 30)), off_t(at + done));
                if (n < 0 && errno == EINTR) continue;
                if (n <= 0)
                    throw std::runtime_error(std::string("cannot hand the grid over: ") +
                                             std::strerror(errno));
                done += uint64_t(n);
            }
            end = at + size;
            out.put(at);
            out.put(size);
            pack(out, loaded->info);
            out.put(uint64_t(loaded->warnings.size()));
            for (const std::string& w : loaded->warnings) out.put(w);
            out.put(loaded->phases.validate);
            out.put(loaded->phases.sanitize);
            out.put(loaded->phases.convert);
        }
    } catch (const VolumeError& e) {
        return "V" + std::string(e.what());
    }
    return "G" + out.bytes;
}
[[maybe_unused]] const bool kVdbConverterKnown =
    registerIsolatedReader("vdb-convert", convertVdbFile);

/// The child's reader for `info`: parses the file whole, checks its grids' statistics and
/// describes every grid, whatever its type. Answers "I" and the count and GridInfo of each, or
/// "V" and the message of what is wrong with the file.
std::string describeVdbFile(const std::string& path)
{
    const openvdb::GridPtrVecPtr grids = parseVdbGrids(path);
    Packer out;
    try {
        if (grids->empty()) fail(path, "the file holds no grids");
        out.put(uint64_t(grids->size()));
        for (const auto& g : *grids) {
            checkFileStatistics(path, *g);
            GridInfo info;
            fillInfo(info, *g, true);
            pack(out, info);
        }
    } catch (const VolumeError& e) {
        return "V" + std::string(e.what());
    }
    return "I" + out.bytes;
}
[[maybe_unused]] const bool kVdbDescriberKnown =
    registerIsolatedReader("vdb-describe", describeVdbFile);

/// The size of the file at `path`; a VolumeError naming it where it cannot be opened.
uint64_t vdbFileSize(const std::string& path)
{
    std::error_code ec;
    const uint64_t size = std::filesystem::file_size(path, ec);
    if (ec) fail(path, "cannot open the file: " + ec.message());
    return size;
}

/// What a child reading `path` answered after its tag `ok`. Throws what is wrong with the file
/// where the child failed or answered "V", and a malformed answer where it answered neither.
std::string childAnswer(const std::string& path, const IsolatedResult& r, char ok)
{
    if (!r.ok) fail(path, r.reason("VDB"));
    if (r.data.empty() || (r.data[0] != ok && r.data[0] != 'V'))
        fail(path, "cannot read: a malformed answer from the reader");
    if (r.data[0] == 'V') throw VolumeError(r.data.substr(1));
    return r.data.substr(1);
}

/// Every grid of a .vdb file, described in the child (describeVdbFile): this process parses
/// nothing.
std::vector<GridInfo> describeInChild(const std::string& path)
{
    const uint64_t fileSize = vdbFileSize(path);
    const std::string answer = childAnswer(
        path, runIsolated("vdb-describe", path, parseRoom(fileSize), vdbSeconds(fileSize)), 'I');
    Unpacker in{answer};
    try {
        const uint64_t count = in.u64();
        if (count > answer.size()) throw std::runtime_error("a malformed answer");
        std::vector<GridInfo> out(count);
        for (GridInfo& info : out) info = unpackInfo(in);
        return out;
    } catch (const std::exception&) {
        fail(path, "cannot read: a malformed answer from the reader");
    }
}

/// A grid read in the child, or why it could not be (VolumeError's message).
struct Converted {
    std::shared_ptr<LoadedGrid> grid;
    std::string error;
};

/// The grids `names` of a .vdb file (an empty name: the first float grid), read in the child
/// (convertVdbFile): each a NanoVDB buffer in memory this process maps from the child's answer
/// file, with the tables still to build (and the file's size in its phases). Throws what is
/// wrong with the whole file.
std::vector<Converted> convertInChild(const std::string& path,
                                      const std::vector<std::string>& names, NanPolicy nan)
{
    const uint64_t fileSize = vdbFileSize(path);
    const int fd = ::memfd_create("vdbmarch-grids", MFD_CLOEXEC);
    if (fd < 0) fail(path, std::string("cannot read: memfd_create: ") + std::strerror(errno));
    const std::shared_ptr<void> closer(nullptr, [fd](void*) { ::close(fd); });
    Packer request;
    request.put(path);
    request.put(uint64_t(nan == NanPolicy::ReplaceWithZero));
    request.put(uint64_t(names.size()));
    for (const std::string& name : names) request.put(name);
    const auto start = std::chrono::steady_clock::now();
    // Its address space holds the parsed file and the converted grids.
    const std::string answer = childAnswer(
        path,
        runIsolated("vdb-convert", request.bytes, convertRoom(fileSize), vdbSeconds(fileSize), fd),
        'G');
    struct stat st {};
    if (::fstat(fd, &st) != 0) fail(path, std::string("cannot read: ") + std::strerror(errno));
    const size_t length = size_t(st.st_size);
    // Copied out of the child's file into memory on huge pages, in pieces on every core: read
    // through a mapping of the file's 4 KiB pages, the tables' pass alone took 0.15 s longer
    // (108 M voxels).
    const std::shared_ptr<void> storage = sharedLarge(length);
    void* base = storage.get();
    constexpr size_t kPiece = size_t(16) << 20;
    std::atomic<int> readError{0};
    tbb::parallel_for(size_t(0), (length + kPiece - 1) / kPiece, [&](size_t k) {
        const size_t end = std::min(length, (k + 1) * kPiece);
        for (size_t at = k * kPiece; at < end && !readError;) {
            const ssize_t n = ::pread(fd, static_cast<char*>(base) + at, end - at, off_t(at));
            if (n < 0 && errno == EINTR) continue;
            if (n <= 0) readError = n < 0 ? errno : EIO;
            at += n > 0 ? size_t(n) : 0;
        }
    });
    if (readError)
        fail(path, std::string("cannot read the converted grid: ") + std::strerror(readError));
    Unpacker in{answer};
    std::vector<Converted> out(in.u64());
    if (out.size() != names.size()) fail(path, "cannot read: a malformed answer from the reader");
    double childSeconds = 0.0, validate = 0.0;
    for (Converted& c : out) {
        if (in.u64() == 0) {
            c.error = in.str();
            continue;
        }
        auto& loaded = c.grid;
        loaded = std::make_shared<LoadedGrid>();
        const uint64_t at = in.u64(), size = in.u64();
        if (size == 0 || at > length || size > length - at)
            fail(path, "cannot read: a malformed answer from the reader");
        loaded->storage = storage;
        loaded->handle = nanovdb::GridHandle<nanovdb::HostBuffer>(
            nanovdb::HostBuffer::createFull(size, static_cast<char*>(base) + at));
        loaded->info = unpackInfo(in);
        loaded->warnings.resize(in.u64());
        for (std::string& w : loaded->warnings) w = in.str();
        LoadPhases& p = loaded->phases;
        p.fileBytes = fileSize;
        p.validate = in.f64();
        p.sanitize = in.f64();
        p.convert = in.f64();
        childSeconds += p.sanitize + p.convert;
        validate = p.validate;
        if (!loaded->grid()) fail(path, "cannot read: a malformed answer from the reader");
    }
    // What the child's own phases leave of the time it took: its start and the hand-over.
    const double handOver = std::max(0.0, secondsSince(start) - validate - childSeconds);
    for (Converted& c : out)
        if (c.grid) c.grid->phases.read = handOver;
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

/// Every node the root reaches lies in the grid's buffer, aligned: NanoVDB's detailed
/// validation of the nodes (which recomputes the checksum byte by byte besides, and checks the
/// leaves' parents where it means the leaves).
bool nodesInBounds(const nanovdb::FloatGrid& grid)
{
    const auto& root = grid.tree().root();
    const auto* lo = reinterpret_cast<const uint8_t*>(&root) + root.memUsage();
    const auto* hi = reinterpret_cast<const uint8_t*>(&grid) + grid.gridSize();
    const auto inside = [&](const auto& node) {
        const auto* p = reinterpret_cast<const uint8_t*>(&node);
        return reinterpret_cast<uintptr_t>(p) % NANOVDB_DATA_ALIGNMENT == 0 && p >= lo &&
               p + sizeof(node) <= hi;
    };
    for (auto upper = root.beginChild(); upper; ++upper) {
        if (!inside(*upper)) return false;
        for (auto lower = upper->beginChild(); lower; ++lower) {
            if (!inside(*lower)) return false;
            for (auto leaf = lower->beginChild(); leaf; ++leaf)
                if (!inside(*leaf)) return false;
        }
    }
    return true;
}

/// Whether the grid's bytes match its stored checksum, NanoVDB's GridChecksum: the CRC-32 of
/// its grid, tree and root records past their first 16 bytes, and the CRC-32 of the list of its
/// nodes' CRC-32s (upper nodes, lower, leaves). zlib's crc32 is the same CRC-32, several times
/// faster than NanoVDB's byte by byte, and the nodes take every core. A grid whose nodes are not
/// laid out level by level takes NanoVDB's own.
bool checksumMatches(const nanovdb::FloatGrid& grid)
{
    const nanovdb::GridChecksum stored(grid.checksum());
    if (stored.mode() == nanovdb::ChecksumMode::Disable) return true;
    if (!grid.isBreadthFirst()) return nanovdb::validateChecksum(grid, stored.mode());
    const auto crc = [](const void* p, size_t bytes) {
        return std::uint_fast32_t(crc32_z(0, static_cast<const Bytef*>(p), bytes));
    };
    const auto& tree = grid.tree();
    constexpr size_t kUnchecked = 16;  // the magic number and the checksum itself
    const size_t head = grid.memUsage() + tree.memUsage() + tree.root().memUsage();
    uint32_t tail = nanovdb::CRC32::EMPTY;
    if (stored.mode() == nanovdb::ChecksumMode::Full && !tree.isEmpty()) {
        const uint32_t n2 = tree.nodeCount(2), n1 = tree.nodeCount(1), n0 = tree.nodeCount(0);
        std::vector<std::uint_fast32_t> nodes(size_t(n2) + n1 + n0);  // NanoVDB's element type
        const auto each = [&](const auto* first, uint32_t count, size_t at) {
            tbb::parallel_for(uint32_t(0), count,
                              [&](uint32_t i) { nodes[at + i] = crc(first + i, sizeof(*first)); });
        };
        each(tree.getFirstNode<2>(), n2, 0);
        each(tree.getFirstNode<1>(), n1, n2);
        each(tree.getFirstNode<0>(), n0, size_t(n2) + n1);
        tail = uint32_t(crc(nodes.data(), nodes.size() * sizeof(nodes[0])));
    }
    const auto* bytes = reinterpret_cast<const uint8_t*>(&grid);
    return nanovdb::GridChecksum(uint32_t(crc(bytes + kUnchecked, head - kUnchecked)), tail) ==
           stored;
}

/// loadNanoVdb of a file whose layout checkNanoVdbLayout passed.
std::shared_ptr<LoadedGrid> loadCheckedNanoVdb(const std::string& path, const LoadOptions& options)
{
    auto out = std::make_shared<LoadedGrid>();
    auto start = std::chrono::steady_clock::now();
    try {
        // The grid `options` name, else the first float grid.
        const auto meta = nanovdb::io::readGridMetaData(path);
        if (meta.empty()) fail(path, "the file holds no grids");
        int64_t index = -1;
        std::string list;
        for (size_t i = 0; i < meta.size(); ++i) {
            list += (list.empty() ? "" : ", ") + meta[i].gridName + " (" +
                    typeName(meta[i].gridType) + ")";
            // NanoVDB's own match by name: its hash too (a damaged name matches neither).
            const bool wanted =
                options.gridName.empty()
                    ? meta[i].gridType == nanovdb::GridType::Float
                    : meta[i].nameKey == nanovdb::io::stringHash(options.gridName) &&
                          meta[i].gridName == options.gridName;
            if (index < 0 && wanted) index = int64_t(i);
        }
        if (index < 0 && options.gridName.empty())
            fail(path, "no float grid (grids: " + list + ")");
        if (index < 0) fail(path, "no grid named '" + options.gridName + "'");
        // Read into memory on huge pages: on small ones the read's page faults took most of it.
        const uint64_t bytes = meta[size_t(index)].gridSize + NANOVDB_DATA_ALIGNMENT;
        out->storage = sharedLarge(bytes);
        const nanovdb::HostBuffer pool = nanovdb::HostBuffer::createPool(bytes, out->storage.get());
        out->handle = nanovdb::io::readGrid(path, uint64_t(index), 0, pool);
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
    // NanoVDB's validation without its byte-by-byte checksum, which took 0.59 s of a 494 MiB
    // grid's load; the same checks follow.
    if (!nanovdb::isValid(*grid, false, false) || !nodesInBounds(*grid) || !checksumMatches(*grid))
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
    // NaN, Inf and negative voxels, in the leaves (tiles carry no such values in a valid fog grid),
    // on every core. A leaf whose values are all finite and not negative is passed at once.
    std::atomic<uint64_t> nonFiniteCount{0}, negativeCount{0};
    auto* leaves = grid->tree().getFirstNode<0>();
    tbb::parallel_for(uint32_t(0), grid->tree().nodeCount(0), [&](uint32_t l) {
        auto& leaf = leaves[l];
        const float* values = leaf.data()->mValues;
        int clean = 1;
        for (int i = 0; i < 512; ++i) clean &= int(finiteNonNegative(values[i]));
        if (clean) return;
        uint64_t bad = 0, below = 0;
        for (uint32_t i = 0; i < 512; ++i) {
            if (!leaf.isActive(i)) continue;
            const float v = leaf.getValue(i);
            if (!std::isfinite(v)) {
                ++bad;
                if (options.nan == NanPolicy::ReplaceWithZero) leaf.setValueOnly(i, 0.0f);
            } else if (v < 0.0f) {
                ++below;
                leaf.setValueOnly(i, 0.0f);
            }
        }
        nonFiniteCount += bad, negativeCount += below;
    });
    const uint64_t nonFinite = nonFiniteCount, negative = negativeCount;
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

/// A loaded grid's majorant cells, and what they took.
void buildMajorants(LoadedGrid& loaded)
{
    LoadPhases& p = loaded.phases;
    const auto start = std::chrono::steady_clock::now();
    buildMajorantCells(*loaded.grid(), loaded.tables);
    p.tables = secondsSince(start);
    p.gridBytes = loaded.handle.size();
    p.majorantBytes = loaded.tables.majorantValues.size() * sizeof(float);
}

}  // namespace

void addBrickTable(LoadedGrid& loaded)
{
    std::call_once(loaded.bricksBuilt, [&] {
        const auto start = std::chrono::steady_clock::now();
        buildBrickTable(*loaded.grid(), loaded.tables);
        LoadPhases& p = loaded.phases;
        p.tables += secondsSince(start);
        const GridTables& t = loaded.tables;
        p.brickBytes = t.brickCells.size() * sizeof(int32_t) +
                       t.brickValues.size() * sizeof(float) + t.tileValues.size() * sizeof(float);
    });
}

GridFile::GridFile(const std::string& path, const std::vector<std::string>& wanted, NanPolicy nan)
    : mPath(path)
{
    try {
        mVdb = sniff(path) == FileKind::OpenVdb;
        if (!mVdb) return;
        const std::vector<Converted> converted = convertInChild(path, wanted, nan);
        for (size_t i = 0; i < converted.size(); ++i) {
            Loaded entry;
            entry.asked.gridName = wanted[i];
            entry.asked.nan = nan;
            entry.grid = converted[i].grid;
            entry.error = converted[i].error;
            if (entry.grid) buildMajorants(*entry.grid);
            mLoaded.push_back(entry);
        }
    } catch (const VolumeError&) {
        throw;
    } catch (const std::exception& e) {
        fail(path, e.what());
    }
}

std::shared_ptr<LoadedGrid> GridFile::load(const LoadOptions& options) const
{
    const std::string& path = mPath;
    for (const Loaded& l : mLoaded) {
        if (l.asked.gridName != options.gridName || l.asked.nan != options.nan) continue;
        if (!l.grid) throw VolumeError(l.error);
        if (options.brickTable) addBrickTable(*l.grid);
        return l.grid;
    }
    try {
        std::shared_ptr<LoadedGrid> loaded;
        if (mVdb) {
            Converted c = convertInChild(path, {options.gridName}, options.nan).at(0);
            if (!c.grid) throw VolumeError(c.error);
            loaded = c.grid;
        } else {
            loaded = loadNanoVdb(path, options);
            std::error_code ec;
            loaded->phases.fileBytes = std::filesystem::file_size(path, ec);
        }
        buildMajorants(*loaded);
        if (options.brickTable) addBrickTable(*loaded);
        mLoaded.push_back({options, loaded, {}});
        return loaded;
    } catch (const VolumeError&) {
        throw;
    } catch (const std::exception& e) {
        fail(path, e.what());
    }
}

std::shared_ptr<LoadedGrid> loadGrid(const std::string& path, const LoadOptions& options)
{
    return GridFile(path, {options.gridName}, options.nan).load(options);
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
        buildMajorants(*loaded);
        addBrickTable(*loaded);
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
    return describeInChild(path);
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
    // The voxel centres of the density's box, sampled by `value` one slab of leaf-aligned x
    // planes at a time (each of the slab's leaves on a core of its own), so that memory holds a
    // slab's leaves, not the box; values other than 0 are kept as active voxels of a fog grid
    // named `name`, and leaves of one value become tiles.
    using Leaf = openvdb::FloatTree::LeafNodeType;
    constexpr int kLeaf = int(Leaf::DIM);
    const int y0 = lo.y() & ~(kLeaf - 1), z0 = lo.z() & ~(kLeaf - 1);
    const int ny = (hi.y() - y0) / kLeaf + 1, nz = (hi.z() - z0) / kLeaf + 1;
    const openvdb::CoordBBox box(lo, hi);
    const double planes = double(hi.x() - lo.x() + 1) * double(1 + channels.size());
    double planesDone = 0.0;
    const auto voxelize = [&](const char* name, const auto& value) {
        auto grid = openvdb::FloatGrid::create(0.0f);
        std::vector<std::unique_ptr<Leaf>> slab(size_t(ny) * size_t(nz));
        for (int x0 = lo.x() & ~(kLeaf - 1); x0 <= hi.x(); x0 += kLeaf) {
            tbb::parallel_for(size_t(0), slab.size(), [&](size_t k) {
                const openvdb::Coord origin(x0, y0 + kLeaf * int(k / size_t(nz)),
                                            z0 + kLeaf * int(k % size_t(nz)));
                auto leaf = std::make_unique<Leaf>(origin, 0.0f, false);
                bool any = false;
                for (openvdb::Index i = 0; i < Leaf::SIZE; ++i) {
                    const openvdb::Coord c = leaf->offsetToGlobalCoord(i);
                    if (!box.isInside(c)) continue;
                    const float v = value(Vec3{float(c.x() * voxelSize), float(c.y() * voxelSize),
                                               float(c.z() * voxelSize)});
                    if (v != 0.0f) {
                        leaf->setValueOn(i, v);
                        any = true;
                    }
                }
                if (any) slab[k] = std::move(leaf);
            });
            for (std::unique_ptr<Leaf>& leaf : slab)
                if (leaf) grid->tree().addLeaf(leaf.release());
            planesDone += double(std::min(x0 + kLeaf - 1, hi.x()) - std::max(x0, lo.x()) + 1);
            if (progress) progress(planesDone / planes);
        }
        openvdb::tools::prune(grid->tree());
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
    fillInfo(info, *grid, true);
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
