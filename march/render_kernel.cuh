// The CUDA render kernel and its launch, specialized by what the scene holds: field type,
// estimator and attenuation variant, lights or none, emission or none, lanes per pixel. The kernel
// calls the same per-pixel function as the CPU backend (integrator.h); what is here is the pixel
// order, the lane policies' set-up and the sample counters. Included only by the translation units
// that instantiate a field type's kernels (render_cuda_*.cu), so that they compile in parallel.
#pragma once

#include "core/cuda_check.h"
#include "march/lanes.cuh"
#include "march/render_launch.h"

#include <cuda_runtime.h>

#include <algorithm>
#include <stdexcept>

namespace vdbm {

namespace detail {

/// Threads per block, and the blocks per SM the compiler leaves registers for: 4 (128
/// registers) for the kernels with lanes, the compiler's choice for the one-lane kernels
/// (docs/design.md, "Decisions").
constexpr int kBlock = kRenderBlock;
constexpr int minBlocks(int lanes) { return lanes > 1 ? 4 : 1; }

/// Pixels are taken in tiles of 8 x 4, one warp's worth (tile order: 8 pixels of a tile's row,
/// its 4 rows, then the next tile to the right): a warp's rays, and the shadow rays they send,
/// then start close together and read the same bricks, and lanes of a warp more often all
/// march or all skip. Tile-order index p is pixel (x, y); false where that lies past the
/// image's right or bottom edge (the last column and row of tiles are padded).
constexpr int kTileW = 8, kTileH = 4;

/// Pixels a launch takes with G lanes a pixel: bands of about 2^20 threads, so that progress
/// comes between them and no launch is long enough to trip a display watchdog.
inline size_t bandPixels(int G) { return size_t(std::max(1, (1 << 20) / G)); }

inline size_t tiledPixelCount(int width, int height)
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

/// Renders pixels [first, first + count) of the image in tile order; G lanes per pixel.
template <Attenuation A, Estimator E, class Field, class Scene, int G, LaneWork W, class Emission>
__global__ void __launch_bounds__(kBlock, minBlocks(G))
    renderKernel(const Field field, const SceneView view, size_t first, int count, float4* out,
                 unsigned long long* counters)
{
    const int tid = blockIdx.x * blockDim.x + threadIdx.x;
    const int lane = tid % G;
    uint64_t primary = 0, shadow = 0;
    int x = 0, y = 0;
    if (tid / G < count && tiledPixel(first + tid / G, view.windowWidth, view.windowHeight, x, y)) {
        const auto& density = makeSampler(field);
        LanePolicy<G, W, Scene> inscatter = lanePolicy<G, W, Scene>(lane);
        const PixelSample p = shadePixel<A, E>(density, view, view.windowX + x, view.windowY + y,
                                               inscatter, Emission{});
        if (lane == 0)
            out[size_t(y) * view.windowWidth + x] =
                make_float4(p.rgba[0], p.rgba[1], p.rgba[2], p.rgba[3]);
        // Lanes that walk the same primary ray count it once (lane 0).
        if (lane == 0) primary = p.primarySamples;
        shadow = p.shadowSamples;
    }
    // One atomic per warp for the sample counters.
    for (int offset = 16; offset > 0; offset /= 2) {
        primary += __shfl_down_sync(0xffffffffu, primary, offset);
        shadow += __shfl_down_sync(0xffffffffu, shadow, offset);
    }
    if ((threadIdx.x & 31) == 0) {
        atomicAdd(&counters[0], (unsigned long long)primary);
        atomicAdd(&counters[1], (unsigned long long)shadow);
    }
}

/// Asked once per kernel and process: the queries cost more than a small frame's kernels.
template <Attenuation A, Estimator E, class Field, class Scene, int G, LaneWork W, class Emission>
const KernelInfo& kernelInfo()
{
    static const KernelInfo info = queryKernel(
        reinterpret_cast<const void*>(renderKernel<A, E, Field, Scene, G, W, Emission>));
    return info;
}

template <Attenuation A, Estimator E, class Field, class Scene, int G, LaneWork W, class Emission>
KernelInfo launchBands(const Field& field, const RenderLaunch& r)
{
    const auto kernel = renderKernel<A, E, Field, Scene, G, W, Emission>;
    const size_t tiled = tiledPixelCount(r.view.windowWidth, r.view.windowHeight);
    const size_t band = bandPixels(G);
    for (size_t first = 0; first < tiled; first += band) {
        const int count = int(std::min(band, tiled - first));
        const int blocks = int((size_t(count) * G + kBlock - 1) / kBlock);
        kernel<<<blocks, kBlock>>>(field, r.view, first, count, r.frame, r.counters);
        VDBM_CUDA_CHECK(cudaGetLastError());
        if (r.progress && *r.progress) {
            // The render's stream alone: an upload beside it (uploadCuda) goes on.
            VDBM_CUDA_CHECK(cudaStreamSynchronize(nullptr));
            (*r.progress)(double(first + size_t(count)) / double(tiled));
        }
    }
    return kernelInfo<A, E, Field, Scene, G, W, Emission>();
}

/// The per-light kernels' group sizes (perLightLanes).
template <class F>
decltype(auto) dispatchLightLanes(int lanes, F&& f)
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

}  // namespace detail

template <class Field>
KernelInfo launchRender(const Field& field, const RenderLaunch& r)
{
    using namespace detail;
    return dispatchEstimator(r.view.march, [&](auto a, auto e) {
        constexpr Attenuation A = decltype(a)::value;
        constexpr Estimator E = decltype(e)::value;
        return dispatchInscatter(r.view.sources(), [&](auto scene) {
            using Scene = decltype(scene);
            return dispatchEmission(r.view.medium, [&](auto emission) -> KernelInfo {
                using Emission = decltype(emission);
                // Lanes are built for the march estimator with lights and no emission
                // (planShadows): per-step with 4 or 8 lanes (validateJob), per-light with
                // perLightLanes. Emission is refused where cudaRendersEmission says so.
                if constexpr (Emission::kAny && !cudaRendersEmission(E, A)) {
                    throw std::invalid_argument(kCudaEmissionAttenuation);
                } else if constexpr (Scene::kAny && E == Estimator::March && !Emission::kAny) {
                    if (r.plan.strategy == ShadowStrategy::PerStep) {
                        if (r.plan.lanes == 4)
                            return launchBands<A, E, Field, Scene, 4, LaneWork::Steps, Emission>(
                                field, r);
                        return launchBands<A, E, Field, Scene, 8, LaneWork::Steps, Emission>(field,
                                                                                             r);
                    }
                    return dispatchLightLanes(r.plan.lanes, [&](auto g) {
                        return launchBands<A, E, Field, Scene, decltype(g)::value, LaneWork::Lights,
                                           Emission>(field, r);
                    });
                } else {
                    return launchBands<A, E, Field, Scene, 1, LaneWork::Lights, Emission>(field, r);
                }
            });
        });
    });
}

}  // namespace vdbm
