// The CUDA backend: one kernel over pixels (times lanes per pixel for the per-light strategy),
// specialized at launch by what the scene holds: field kind, attenuation variant, lights or
// none, lanes per pixel. It calls the same per-pixel function as the CPU backend
// (integrator.h); what is here is only launch, memory and the warp reduction of light sums.
#include "march/cuda_check.h"
#include "march/frame_stage.h"
#include "march/render.h"

#include <cuda_runtime.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <stdexcept>
#include <string>

namespace vdbm {

namespace {

/// Device memory owned for the length of one render.
template <class T>
struct DeviceArray {
    T* ptr = nullptr;
    size_t count = 0;
    explicit DeviceArray(size_t n, const char* what) : count(n)
    {
        if (n == 0) return;
        const cudaError_t err = cudaMalloc(&ptr, n * sizeof(T));
        if (err == cudaErrorMemoryAllocation) {
            cudaGetLastError();
            char buf[160];
            std::snprintf(buf, sizeof buf, "CUDA: out of device memory allocating %.1f MiB for %s",
                          double(n * sizeof(T)) / (1 << 20), what);
            throw std::runtime_error(buf);
        }
        VDBM_CUDA_CHECK(err);
    }
    ~DeviceArray() { cudaFree(ptr); }
    /// Copies `count` values from the host (nothing when the array is empty).
    void upload(const T* host)
    {
        if (count)
            VDBM_CUDA_CHECK(cudaMemcpy(ptr, host, count * sizeof(T), cudaMemcpyHostToDevice));
    }
    DeviceArray(const DeviceArray&) = delete;
    DeviceArray& operator=(const DeviceArray&) = delete;
};

/// Adds v over the G lanes of this lane's group (`mask`): every lane of it ends with the sum.
template <int G>
__device__ VDBM_FORCEINLINE void groupSum(unsigned mask, Vec3& v)
{
#pragma unroll
    for (int offset = G / 2; offset > 0; offset /= 2) {
        v.x += __shfl_xor_sync(mask, v.x, offset, G);
        v.y += __shfl_xor_sync(mask, v.y, offset, G);
        v.z += __shfl_xor_sync(mask, v.z, offset, G);
    }
}

/// The per-light strategy's light policy: lane `lane` of a group of G lanes (a segment of a
/// warp) takes lights lane, lane + G, ...; the group's sums are added with shuffles, so every
/// lane of the group holds the total and the primary march stays the same on all of them.
template <int G>
struct LaneLights : AllLights {
    unsigned mask = 0xffffffffu;
    template <Attenuation A, Estimator E = Estimator::March, class Density>
    __device__ Vec3 operator()(const Density& density, const SceneView& s, Vec3 x, Vec3 rayDir,
                               uint32_t key, uint64_t& samples) const
    {
        Vec3 sum = AllLights::operator()<A, E>(density, s, x, rayDir, key, samples);
        groupSum<G>(mask, sum);
        return sum;
    }
};

/// The per-step strategy's light policy: the G lanes of a group (a segment of a warp) walk the
/// same primary ray, sample for sample, and deal its lit steps out: the group's c-th lit step
/// goes to lane c % G, which keeps the step's position, key and weight. When each lane holds
/// one, the G lanes march their steps' shadow rays (toward every light) at once. At the ray's
/// end the lanes still holding a step march theirs, and the group adds its lanes' radiance
/// with shuffles, so that every lane holds the ray's total. The samples are inline's; only the
/// order of the radiance sum differs.
///
/// With `sharedReads` the group also reads the primary ray G samples at a time: asked for
/// index i outside the G it holds, lane k reads index i + k (the position inline computes for
/// it), and each index's value comes from its lane by a shuffle. The walk's reads are then in
/// flight together and not repeated on every lane; values the walk skips past are read and
/// dropped (the counts stay inline's: samples the walk takes).
template <int G>
struct StepLanes : AllLights {
    static constexpr bool kDealsSteps = true;
    unsigned mask = 0xffffffffu;
    int lane = 0;
    bool sharedReads = true;
    int held = 0;  ///< lit steps dealt since the group last marched: lanes [0, held) hold one
    Vec3 x{0.0f}, weight{0.0f};
    uint32_t key = 0;
    // The G samples held: indices [base, base + G) of the steps of length dt from t0.
    int base = 0;
    float baseT0 = kInf, baseDt = 0.0f, read = 0.0f;

    template <class Along>
    __device__ float sample(const Along& along, int i, int n, float t0, float dt, float u,
                            float ti)
    {
        if (!sharedReads) return along(ti);
        if (t0 != baseT0 || dt != baseDt || i < base || i >= base + G) {
            base = i;
            baseT0 = t0;
            baseDt = dt;
            const int k = i + lane;
            read = k < n ? along(t0 + (float(k) + u) * dt) : 0.0f;
        }
        return __shfl_sync(mask, read, i - base, G);
    }

    template <Attenuation A, Estimator E, class Density>
    __device__ void addStep(const Density& density, const SceneView& s, Vec3 at, Vec3 rayDir,
                            uint32_t stepKey, Vec3 stepWeight, Vec3& radiance, uint64_t& samples)
    {
        if (held == lane) {
            x = at;
            key = stepKey;
            weight = stepWeight;
        }
        if (++held == G) {
            radiance += weight * AllLights::operator()<A, E>(density, s, x, rayDir, key, samples);
            held = 0;
        }
    }

    template <Attenuation A, Estimator E, class Density>
    __device__ void endRay(const Density& density, const SceneView& s, Vec3 rayDir, Vec3& radiance,
                           uint64_t& samples)
    {
        if (lane < held)
            radiance += weight * AllLights::operator()<A, E>(density, s, x, rayDir, key, samples);
        held = 0;
        groupSum<G>(mask, radiance);
    }
};

/// The split strategy's light policy: lane `lane` of a group of G marches its part of the
/// pixel's primary ray (integrator.h, planSplit), after the group's first pass has written its
/// chunks to shared memory; at the ray's end the lanes' parts meet in shared memory and every
/// lane takes the ray's radiance and transmittance (joinSplit). Each lane keeps its own part's
/// sample counts where the ray holds its part (the kernel adds the lanes' counts), so a timed
/// warp's busiest lane is a lane's part, as for the other strategies.
template <int G>
struct SplitLanes : AllLights {
    static constexpr bool kSplitsRay = true;
    unsigned mask = 0xffffffffu;
    int lane = 0;
    SplitChunk* chunks = nullptr;  ///< the group's G * kSplitChunksPerLane, in shared memory
    SplitLane* parts = nullptr;    ///< the group's G parts of the ray, in shared memory

    template <class Along>
    __device__ SplitRange split(const Along& along, const SceneView& s, float t0, float dt, float u,
                                int n) const
    {
        readSplitChunks(along, t0, dt, u, n, s.march.minDensity, splitLitCost(s), lane, G, chunks);
        __syncwarp(mask);
        return planSplit(chunks, G, n, lane);
    }

    __device__ void joinLanes(Vec3& radiance, Vec3& transmittance, bool cut, uint64_t& primary,
                              uint64_t& shadow) const
    {
        parts[lane] = SplitLane{radiance, transmittance, cut, primary, shadow};
        __syncwarp(mask);
        const int lanesCounted = splitLanesCounted(parts, G);
        const SplitLane ray = joinSplit(parts, lanesCounted);
        const bool counted = lane < lanesCounted;
        // Every lane has read the parts (and the chunks) before the next ray writes them.
        __syncwarp(mask);
        radiance = ray.radiance;
        transmittance = ray.transmittance;
        if (!counted) primary = shadow = 0;
    }
};

/// What the G lanes of a pixel share: its lights (per-light), its lit steps (per-step) or its
/// primary ray's parts (split).
enum class LaneWork : uint8_t { Lights, Steps, Split };

/// The shuffle mask of the group of G lanes that this thread belongs to.
template <int G>
__device__ unsigned groupMask()
{
    const unsigned warpLane = threadIdx.x & 31u;
    return (G == 32 ? 0xffffffffu : ((1u << G) - 1u)) << (warpLane & ~unsigned(G - 1));
}

/// The light policy of lane `lane` of its group: per-light's, per-step's or split's with G > 1
/// lanes a pixel, else the scene's own (Lights: all lights inline, or none).
template <int G, LaneWork W, class Lights>
using PolicyFor = std::conditional_t<
    (G == 1), Lights,
    std::conditional_t<W == LaneWork::Steps, StepLanes<G>,
                       std::conditional_t<W == LaneWork::Split, SplitLanes<G>, LaneLights<G>>>>;

template <int G, LaneWork W, class Lights>
__device__ PolicyFor<G, W, Lights> lanePolicy(int lane, bool sharedReads)
{
    PolicyFor<G, W, Lights> l{};
    if constexpr (G > 1) {
        l.mask = groupMask<G>();
        if constexpr (W == LaneWork::Steps) {
            l.lane = lane;
            l.sharedReads = sharedReads;
        } else if constexpr (W == LaneWork::Split) {
            l.lane = lane;
        } else {
            l.first = lane;
            l.stride = G;
        }
    }
    return l;
}

/// Renders pixels [first, first + count) of the image; G lanes per pixel.
// Threads per block, and the blocks per SM the compiler must leave registers for
// (VDBMARCH_CUDA_MIN_BLOCKS, a CMake cache option, for every kernel; 0: 4 for the per-light
// kernels, the compiler's choice for the rest). On an H100 (docs/results/gpu.md, run 3) four
// blocks (128 registers) made every per-light row 4-20% faster and most inline rows with
// shadows 3-15% slower.
constexpr int kBlock = 128;
#if VDBM_CUDA_MIN_BLOCKS > 0
#define VDBM_LAUNCH_BOUNDS(G) __launch_bounds__(kBlock, VDBM_CUDA_MIN_BLOCKS)
#else
#define VDBM_LAUNCH_BOUNDS(G) __launch_bounds__(kBlock, (G) > 1 ? 4 : 1)
#endif

/// Pixels are taken in tiles of 8 x 4, one warp's worth (tile order: 8 pixels of a tile's row,
/// its 4 rows, then the next tile to the right): a warp's rays, and the shadow rays they send,
/// then start close together and read the same bricks, and lanes of a warp more often all
/// march or all skip. Tile-order index p is pixel (x, y); false where that lies past the
/// image's right or bottom edge (the last column and row of tiles are padded).
constexpr int kTileW = 8, kTileH = 4;

/// Pixels a launch takes with G lanes a pixel: bands of about 2^20 threads, so that progress
/// comes between them and no launch is long enough to trip a display watchdog.
inline size_t bandPixels(int G) { return size_t(std::max(1, (1 << 20) / G)); }

__host__ __device__ inline size_t tiledPixelCount(int width, int height)
{
    return size_t((width + kTileW - 1) / kTileW) * kTileW * size_t((height + kTileH - 1) / kTileH) *
           kTileH;
}

__device__ inline bool tiledPixel(size_t p, int width, int height, int& x, int& y)
{
    constexpr int kTile = kTileW * kTileH;
    const size_t tilesX = size_t((width + kTileW - 1) / kTileW);
    const size_t tile = p / kTile;
    const int within = int(p % kTile);
    x = int(tile % tilesX) * kTileW + within % kTileW;
    y = int(tile / tilesX) * kTileH + within / kTileW;
    return x < width && y < height;
}

/// A warp's clocks as the kernel writes them (WarpTime on the host).
struct WarpClock {
    unsigned long long startNs, startCycle, endNs, endCycle, samples;
    unsigned busiestLane, sm;
};

__device__ inline unsigned long long globalTimerNs()
{
    unsigned long long t;
    asm volatile("mov.u64 %0, %%globaltimer;" : "=l"(t));
    return t;
}

__device__ inline unsigned smId()
{
    unsigned id;
    asm volatile("mov.u32 %0, %%smid;" : "=r"(id));
    return id;
}

/// Warps are numbered over all bands: band `first` (a pixel index in tile order) begins at
/// warp first * G / 32 (bands are whole warps: 2^20 / G pixels).
__device__ inline WarpClock& warpClock(WarpClock* clocks, size_t first, int G)
{
    return clocks[(first * G + blockIdx.x * blockDim.x + threadIdx.x) / 32];
}

/// Grid samples a kernel's march reads at once (density/grid.h, BasicGridSampler; integrator.h,
/// SampleWindow): VDBMARCH_CUDA_READ_AHEAD, a CMake cache option, for the one-lane kernels; the
/// G > 1 kernels, held to 128 registers by their launch bound, read one at a time (with four
/// they spilled 80-240 bytes more: docs/results/read-ahead-2026-12-17.md).
#ifndef VDBM_CUDA_READ_AHEAD
#define VDBM_CUDA_READ_AHEAD 1
#endif
constexpr int kernelReadAhead(int G) { return G == 1 ? VDBM_CUDA_READ_AHEAD : 1; }

template <Attenuation A, Estimator E, class Field, class Lights, int G, LaneWork W>
__global__ void VDBM_LAUNCH_BOUNDS(G) renderKernel(const Field field, const SceneView view, size_t first, int count, float4* out,
                 unsigned long long* counters, WarpClock* clocks, bool sharedReads)
{
    // Timed warps (clocks non-null) store their start at once, so that no register holds it
    // over the march.
    if (clocks && (threadIdx.x & 31) == 0) {
        WarpClock& c = warpClock(clocks, first, G);
        c.startNs = globalTimerNs();
        c.startCycle = clock64();
    }
    const int tid = blockIdx.x * blockDim.x + threadIdx.x;
    const int lane = tid % G;
    uint64_t primary = 0, shadow = 0;
    int x = 0, y = 0;
    if (tid / G < count && tiledPixel(first + tid / G, view.width, view.height, x, y)) {
        const auto& density = makeSampler<kernelReadAhead(G)>(field);
        PolicyFor<G, W, Lights> lights = lanePolicy<G, W, Lights>(lane, sharedReads);
        if constexpr (G > 1 && W == LaneWork::Split) {
            // Raw words: shared memory takes no constructors. 18 KiB a block.
            __shared__ uint4
                chunkWords[(kBlock * kSplitChunksPerLane * sizeof(SplitChunk) + 15) / 16];
            __shared__ uint4 partWords[(kBlock * sizeof(SplitLane) + 15) / 16];
            const unsigned group = threadIdx.x / G * G;
            lights.chunks = reinterpret_cast<SplitChunk*>(chunkWords) + group * kSplitChunksPerLane;
            lights.parts = reinterpret_cast<SplitLane*>(partWords) + group;
        }
        const PixelSample p = shadePixel<A, E>(density, view, x, y, lights);
        if (lane == 0)
            out[size_t(y) * view.width + x] =
                make_float4(p.rgba[0], p.rgba[1], p.rgba[2], p.rgba[3]);
        // Lanes that walk the same primary ray count it once (lane 0); split's lanes each count
        // their own part.
        if (lane == 0 || W == LaneWork::Split) primary = p.primarySamples;
        shadow = p.shadowSamples;
    }
    const unsigned busiest =
        clocks ? __reduce_max_sync(0xffffffffu, unsigned(min(primary + shadow, uint64_t(~0u))))
               : 0u;
    // One atomic per warp for the sample counters.
    for (int offset = 16; offset > 0; offset /= 2) {
        primary += __shfl_down_sync(0xffffffffu, primary, offset);
        shadow += __shfl_down_sync(0xffffffffu, shadow, offset);
    }
    if ((threadIdx.x & 31) == 0) {
        atomicAdd(&counters[0], (unsigned long long)primary);
        atomicAdd(&counters[1], (unsigned long long)shadow);
        if (clocks) {
            WarpClock& c = warpClock(clocks, first, G);
            c.endCycle = clock64();
            c.endNs = globalTimerNs();
            c.samples = primary + shadow;
            c.busiestLane = busiest;
            c.sm = smId();
        }
    }
}

template <class F>
decltype(auto) dispatchLanes(int lanes, F&& f)
{
    switch (lanes) {
        case 2:
            return f(std::integral_constant<int, 2>{});
        case 4:
            return f(std::integral_constant<int, 4>{});
        case 8:
            return f(std::integral_constant<int, 8>{});
        case 32:
            return f(std::integral_constant<int, 32>{});
        default:
            break;
    }
    return f(std::integral_constant<int, 1>{});
}

/// The field on the device: a grid's pointers replaced by its device copies. The CUDA backend
/// specializes grids, noise clouds, other single procedural fields (one kind switch per
/// sample) and sums.
template <class F>
decltype(auto) dispatchDeviceField(const DensitySpec& spec, const GridField& deviceGrid,
                                   const MeshBoundsView& deviceBounds, bool specialize, F&& f)
{
    if (spec.hasBounds) {
        if (spec.hasGrid) return f(MeshBounded<GridField>{deviceGrid, deviceBounds});
        return f(MeshBounded<FieldSum>{sumOfLeaves(spec.leaves), deviceBounds});
    }
    if (spec.hasGrid) return f(deviceGrid);
    if (spec.leaves.size() == 1 && specialize) {
        if (spec.leaves[0].kind == FieldKind::Noise) return f(spec.leaves[0].noise);
        return f(spec.leaves[0]);
    }
    return f(sumOfLeaves(spec.leaves));
}

/// What the compiler and the occupancy calculator say of a kernel (device 0).
struct KernelInfo {
    int registers = 0, localBytes = 0;
    double occupancy = 0.0;  ///< resident threads per SM / the SM's maximum
};

KernelInfo queryKernel(const void* kernel)
{
    cudaFuncAttributes attr{};
    VDBM_CUDA_CHECK(cudaFuncGetAttributes(&attr, kernel));
    int blocks = 0, device = 0, maxThreads = 0;
    VDBM_CUDA_CHECK(cudaOccupancyMaxActiveBlocksPerMultiprocessor(&blocks, kernel, kBlock, 0));
    VDBM_CUDA_CHECK(cudaGetDevice(&device));
    VDBM_CUDA_CHECK(
        cudaDeviceGetAttribute(&maxThreads, cudaDevAttrMaxThreadsPerMultiProcessor, device));
    KernelInfo k;
    k.registers = attr.numRegs;
    k.localBytes = int(attr.localSizeBytes);
    k.occupancy = maxThreads > 0 ? double(blocks * kBlock) / maxThreads : 0.0;
    return k;
}

/// Asked once per kernel and process: the queries cost more than a small frame's kernels.
template <Attenuation A, Estimator E, class Field, class Lights, int G, LaneWork W>
const KernelInfo& kernelInfo()
{
    static const KernelInfo info =
        queryKernel(reinterpret_cast<const void*>(renderKernel<A, E, Field, Lights, G, W>));
    return info;
}

/// A pair of events around the render's kernels.
struct KernelTimer {
    cudaEvent_t start = nullptr, stop = nullptr;
    KernelTimer()
    {
        VDBM_CUDA_CHECK(cudaEventCreate(&start));
        VDBM_CUDA_CHECK(cudaEventCreate(&stop));
    }
    ~KernelTimer()
    {
        cudaEventDestroy(start);
        cudaEventDestroy(stop);
    }
    double seconds() const
    {
        float ms = 0.0f;
        VDBM_CUDA_CHECK(cudaEventElapsedTime(&ms, start, stop));
        return 1e-3 * double(ms);
    }
    KernelTimer(const KernelTimer&) = delete;
    KernelTimer& operator=(const KernelTimer&) = delete;
};

}  // namespace

double measureCudaBandwidth()
{
    if (!probeCuda().available) return 0.0;
    const size_t bytes = size_t(1) << 30;
    DeviceArray<char> a(bytes, "the bandwidth test"), b(bytes, "the bandwidth test");
    VDBM_CUDA_CHECK(cudaMemset(a.ptr, 1, bytes));
    VDBM_CUDA_CHECK(cudaMemcpy(b.ptr, a.ptr, bytes, cudaMemcpyDeviceToDevice));  // warm-up
    cudaEvent_t start, stop;
    VDBM_CUDA_CHECK(cudaEventCreate(&start));
    VDBM_CUDA_CHECK(cudaEventCreate(&stop));
    const int reps = 10;
    VDBM_CUDA_CHECK(cudaEventRecord(start));
    for (int i = 0; i < reps; ++i)
        VDBM_CUDA_CHECK(cudaMemcpy(b.ptr, a.ptr, bytes, cudaMemcpyDeviceToDevice));
    VDBM_CUDA_CHECK(cudaEventRecord(stop));
    VDBM_CUDA_CHECK(cudaEventSynchronize(stop));
    float ms = 0.0f;
    VDBM_CUDA_CHECK(cudaEventElapsedTime(&ms, start, stop));
    cudaEventDestroy(start);
    cudaEventDestroy(stop);
    return 2.0 * double(bytes) * reps / (double(ms) * 1e-3) / 1e9;
}

CudaDevice probeCuda()
{
    CudaDevice d;
    int count = 0;
    const cudaError_t err = cudaGetDeviceCount(&count);
    if (err != cudaSuccess) {
        cudaGetLastError();
        d.reason = err == cudaErrorNoDevice || err == cudaErrorInsufficientDriver
                       ? std::string("no CUDA device (no GPU or no driver on this machine)")
                       : std::string("no CUDA device (") + cudaGetErrorString(err) + ")";
        return d;
    }
    if (count == 0) {
        d.reason = "no CUDA device";
        return d;
    }
    cudaDeviceProp prop{};
    if (cudaGetDeviceProperties(&prop, 0) != cudaSuccess) {
        cudaGetLastError();
        d.reason = "cannot query CUDA device 0";
        return d;
    }
    d.available = true;
    d.name = prop.name;
    d.multiprocessors = prop.multiProcessorCount;
    return d;
}

RenderStats renderCuda(const DensitySpec& density, const RenderJob& job, Image& image,
                       ShadowStrategy strategy, const ProgressFn& progress,
                       std::vector<WarpTime>* warps)
{
    validateJob(job);
    const CudaDevice dev = probeCuda();
    if (!dev.available) throw std::runtime_error("CUDA backend: " + dev.reason);
    VDBM_CUDA_CHECK(cudaSetDevice(0));
    const auto setupStart = std::chrono::steady_clock::now();

    // Scene data on the device: lights, the grid buffer, its majorant cells and bricks, the
    // framebuffer, two counters.
    DeviceArray<Light> lights(job.lights.size(), "the lights");
    lights.upload(job.lights.data());
    // The grid buffer only where there is no brick table: samples read the bricks, and only
    // the tree path (BrickTable's fallback) reads the tree.
    const BrickTable& hostBricks = density.grid.bricks;
    const bool table = density.hasGrid && hostBricks.cells;
    const size_t gridBytes =
        density.hasGrid && !table ? size_t(density.grid.grid->gridSize()) : 0;
    DeviceArray<char> grid(gridBytes, "the grid");
    grid.upload(reinterpret_cast<const char*>(density.grid.grid));
    const MajorantGrid& hostMajorants = density.grid.majorants;
    const size_t majorantCount = density.hasGrid && hostMajorants.values
                                     ? size_t(hostMajorants.n[0]) * hostMajorants.n[1] *
                                           hostMajorants.n[2]
                                     : 0;
    DeviceArray<float> majorants(majorantCount, "the grid's majorant cells");
    majorants.upload(hostMajorants.values);
    DeviceArray<int32_t> brickCells(
        table ? size_t(hostBricks.n[0]) * hostBricks.n[1] * hostBricks.n[2] : 0,
        "the grid's brick table");
    DeviceArray<float> bricks(table ? size_t(hostBricks.brickCount) * BrickTable::kVoxels : 0,
                              "the grid's bricks");
    DeviceArray<float> tiles(table ? hostBricks.tileCount : 0, "the grid's tile values");
    brickCells.upload(hostBricks.cells);
    bricks.upload(hostBricks.bricks);
    tiles.upload(hostBricks.tiles);
    GridField deviceGrid = density.grid;
    deviceGrid.grid = table ? nullptr : reinterpret_cast<const nanovdb::FloatGrid*>(grid.ptr);
    deviceGrid.majorants.values = majorantCount ? majorants.ptr : nullptr;
    deviceGrid.bricks.cells = table ? brickCells.ptr : nullptr;
    deviceGrid.bricks.bricks = bricks.ptr;
    deviceGrid.bricks.tiles = tiles.ptr;
    // A bounding mesh's BVH: nodes, triangles in leaf order, their ids.
    const MeshBoundsView& hostBounds = density.bounds;
    const bool mesh = density.hasBounds;
    DeviceArray<BvhNode> meshNodes(mesh ? hostBounds.nodeCount : 0, "the mesh BVH");
    DeviceArray<float> meshVerts(mesh ? 9 * size_t(hostBounds.triCount) : 0, "the mesh triangles");
    DeviceArray<uint32_t> meshIds(mesh ? hostBounds.triCount : 0, "the mesh triangle ids");
    MeshBoundsView deviceBounds = hostBounds;
    if (mesh) {
        meshNodes.upload(hostBounds.nodes);
        meshVerts.upload(hostBounds.verts);
        meshIds.upload(hostBounds.triIds);
        deviceBounds.nodes = meshNodes.ptr;
        deviceBounds.verts = meshVerts.ptr;
        deviceBounds.triIds = meshIds.ptr;
    }
    const size_t pixels = size_t(job.width) * job.height;
    DeviceArray<float4> frame(pixels, "the framebuffer");
    DeviceArray<unsigned long long> counters(2, "the sample counters");
    VDBM_CUDA_CHECK(cudaMemset(counters.ptr, 0, 2 * sizeof(unsigned long long)));
    KernelTimer timer;
    VDBM_CUDA_CHECK(cudaDeviceSynchronize());

    RenderStats stats;
    SceneView view = makeSceneView(job, lights.ptr);
    const ShadowPlan plan = planShadows(density, job, strategy, dev.multiprocessors);
    const bool perStep = plan.strategy == ShadowStrategy::PerStep;
    const bool split = plan.strategy == ShadowStrategy::Split;
    const int lanes = plan.lanes;
    // Warp clocks: every band's blocks, four warps each (lanes is the kernel's G: planShadows
    // gives 1 without lights and for the other estimators, whose kernels are built with G = 1).
    const size_t tiled = tiledPixelCount(job.width, job.height);
    const size_t lastBand = (tiled - 1) / bandPixels(lanes) * bandPixels(lanes);
    const size_t warpSlots =
        warps ? lastBand * lanes / 32 +
                    ((tiled - lastBand) * lanes + kBlock - 1) / kBlock * (kBlock / 32)
              : 0;
    DeviceArray<WarpClock> clocks(warpSlots, "the warp clocks");
    if (warpSlots) VDBM_CUDA_CHECK(cudaMemset(clocks.ptr, 0, warpSlots * sizeof(WarpClock)));
    const auto start = std::chrono::steady_clock::now();
    VDBM_CUDA_CHECK(cudaEventRecord(timer.start));
    const bool specialize = job.specializeKernels;
    dispatchDeviceField(
        density, deviceGrid, deviceBounds, specialize,
        [&](const auto& field) {
            using Field = std::decay_t<decltype(field)>;
            dispatchEstimator(job.march, [&](auto a, auto e) {
                constexpr Estimator E = decltype(e)::value;
                dispatchLights(specialize ? view.lightCount : 1, [&](auto l) {
                    using Lights = decltype(l);
                    const auto launch = [&](auto g, auto work) {
                        constexpr int G = decltype(g)::value;
                        constexpr LaneWork W = decltype(work)::value;
                        constexpr Attenuation A = decltype(a)::value;
                        const auto kernel = renderKernel<A, E, Field, Lights, G, W>;
                        const KernelInfo& info = kernelInfo<A, E, Field, Lights, G, W>();
                        stats.registers = info.registers;
                        stats.localBytes = info.localBytes;
                        stats.occupancy = info.occupancy;
                        // Bands (bandPixels) count pixels in tile order (tiledPixel).
                        if (warps && G != lanes)
                            throw std::logic_error("CUDA backend: warp clocks sized for " +
                                                   std::to_string(lanes) + " lanes, kernel has " +
                                                   std::to_string(G));
                        const size_t band = bandPixels(G);
                        for (size_t first = 0; first < tiled; first += band) {
                            const int count = int(std::min(band, tiled - first));
                            const int blocks = int((size_t(count) * G + kBlock - 1) / kBlock);
                            kernel<<<blocks, kBlock>>>(field, view, first, count, frame.ptr,
                                                       counters.ptr, clocks.ptr,
                                                       job.stepSharedReads);
                            VDBM_CUDA_CHECK(cudaGetLastError());
                            if (progress) {
                                VDBM_CUDA_CHECK(cudaDeviceSynchronize());
                                progress(double(first + size_t(count)) / double(tiled));
                            }
                        }
                        return 0;
                    };
                    using Work = LaneWork;
                    // Without lights there is one lane per pixel: no other kernel is built.
                    // Per-step and split are built for 4 and 8 lanes (validateJob), split for
                    // a grid without a bounding mesh only (planShadows).
                    if constexpr (Lights::kAny && E == Estimator::March) {
                        const auto fourOrEight = [&](auto work) {
                            return lanes == 4 ? launch(std::integral_constant<int, 4>{}, work)
                                              : launch(std::integral_constant<int, 8>{}, work);
                        };
                        if (split) {
                            if constexpr (std::is_same_v<Field, GridField>)
                                return fourOrEight(std::integral_constant<Work, Work::Split>{});
                            else
                                throw std::logic_error("CUDA backend: split is built for grids "
                                                       "without a bounding mesh only");
                        }
                        if (perStep)
                            return fourOrEight(std::integral_constant<Work, Work::Steps>{});
                        return dispatchLanes(lanes, [&](auto g) {
                            return launch(g, std::integral_constant<Work, Work::Lights>{});
                        });
                    } else {
                        return launch(std::integral_constant<int, 1>{},
                                      std::integral_constant<Work, Work::Lights>{});
                    }
                });
                return 0;
            });
            return 0;
        });
    const auto launched = std::chrono::steady_clock::now();
    VDBM_CUDA_CHECK(cudaEventRecord(timer.stop));
    // While the kernels run: a new Image's memory is zeroed here, not after them.
    image.width = job.width;
    image.height = job.height;
    image.rgba.resize(pixels * 4);
    VDBM_CUDA_CHECK(cudaEventSynchronize(timer.stop));
    const auto finished = std::chrono::steady_clock::now();
    copyFrameToHost(image.rgba.data(), frame.ptr, pixels * sizeof(float4));
    const auto copied = std::chrono::steady_clock::now();
    unsigned long long counts[2] = {0, 0};
    VDBM_CUDA_CHECK(cudaMemcpy(counts, counters.ptr, sizeof counts, cudaMemcpyDeviceToHost));
    const auto end = std::chrono::steady_clock::now();
    if (warps) {
        std::vector<WarpClock> raw(warpSlots);
        VDBM_CUDA_CHECK(cudaMemcpy(raw.data(), clocks.ptr, warpSlots * sizeof(WarpClock),
                                   cudaMemcpyDeviceToHost));
        warps->resize(warpSlots);
        for (size_t i = 0; i < warpSlots; ++i) {
            WarpTime& w = (*warps)[i];
            w.startNs = raw[i].startNs;
            w.endNs = raw[i].endNs;
            w.cycles = raw[i].endCycle - raw[i].startCycle;
            w.samples = raw[i].samples;
            w.busiestLane = raw[i].busiestLane;
            w.sm = raw[i].sm;
        }
    }

    stats.backend = "cuda";
    stats.device = dev.name + (lanes > 1 ? std::string(", ") + strategyName(plan.strategy) + " " +
                                               std::to_string(lanes) + " lanes"
                                         : std::string());
    if (plan.fallback)
        stats.device += std::string(", inline (") + plan.fallback + ")";
    else if (strategy == ShadowStrategy::Auto)
        stats.device += lanes > 1 ? " (auto)" : ", inline (auto)";
    stats.densitySamples = counts[0] + counts[1];
    stats.shadowSamples = counts[1];
    const auto seconds = [](auto from, auto to) {
        return std::chrono::duration<double>(to - from).count();
    };
    stats.seconds = seconds(start, end);
    stats.kernelSeconds = timer.seconds();
    stats.launchSeconds = seconds(start, launched);
    stats.copySeconds = seconds(finished, copied);
    stats.setupSeconds = seconds(setupStart, start);
    return stats;
}

}  // namespace vdbm
