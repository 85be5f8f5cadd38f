// The CPU backend's tiles: a tbb::parallel_for over 16 x 16 tiles calling the per-pixel
// function (integrator.h) the CUDA kernel calls. Each field type's loops are instantiated in a
// translation unit of their own (render_cpu_*.cpp), so they compile in parallel.
#pragma once

#include "march/render.h"

#include <tbb/blocked_range2d.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <mutex>

namespace vdbm {

/// Density samples a frame took.
struct SampleCounts {
    uint64_t primary = 0, shadow = 0;
};

/// Renders every pixel of `image` (sized by the caller) for a field of type Field.
/// Defined for the types dispatchField yields.
template <class Field>
SampleCounts renderCpuField(const Field& field, const SceneView& view, Image& image,
                            const ProgressFn& progress);

namespace detail {

constexpr int kTile = 16;

template <Attenuation A, Estimator E, class Field, class Inscatter, class Emission>
SampleCounts renderTiles(const Field& field, const SceneView& view, const Inscatter& inscatter,
                         const Emission& emission, Image& image, const ProgressFn& progress)
{
    tbb::enumerable_thread_specific<SampleCounts> samples;
    const int width = view.windowWidth, height = view.windowHeight;
    const int tilesX = (width + kTile - 1) / kTile, tilesY = (height + kTile - 1) / kTile;
    const int totalTiles = tilesX * tilesY;
    std::atomic<int> done{0};
    std::mutex progressMutex;
    tbb::parallel_for(
        tbb::blocked_range2d<int>(0, tilesY, 1, 0, tilesX, 1),
        [&](const tbb::blocked_range2d<int>& r) {
            const auto& density = makeSampler(field);
            SampleCounts& local = samples.local();
            for (int ty = r.rows().begin(); ty < r.rows().end(); ++ty) {
                for (int tx = r.cols().begin(); tx < r.cols().end(); ++tx) {
                    const int y1 = std::min(height, (ty + 1) * kTile),
                              x1 = std::min(width, (tx + 1) * kTile);
                    for (int y = ty * kTile; y < y1; ++y)
                        for (int x = tx * kTile; x < x1; ++x) {
                            const PixelSample p =
                                shadePixel<A, E>(density, view, view.windowX + x, view.windowY + y,
                                                 inscatter, emission);
                            float* out = &image.rgba[(size_t(y) * width + x) * 4];
                            for (int c = 0; c < 4; ++c) out[c] = p.rgba[c];
                            local.primary += p.primarySamples;
                            local.shadow += p.shadowSamples;
                        }
                    const int finished = ++done;
                    if (progress) {
                        std::unique_lock<std::mutex> lock(progressMutex, std::try_to_lock);
                        if (lock.owns_lock()) progress(double(finished) / totalTiles);
                    }
                }
            }
        });
    SampleCounts total;
    for (const SampleCounts& v : samples) total.primary += v.primary, total.shadow += v.shadow;
    return total;
}

}  // namespace detail

template <class Field>
SampleCounts renderCpuField(const Field& field, const SceneView& view, Image& image,
                            const ProgressFn& progress)
{
    return dispatchEstimator(view.march, [&](auto a, auto e) {
        return dispatchInscatter(view.sources(), [&](auto inscatter) {
            return dispatchEmission(view.medium, [&](auto emission) {
                return detail::renderTiles<decltype(a)::value, decltype(e)::value>(
                    field, view, inscatter, emission, image, progress);
            });
        });
    });
}

// Instantiated in render_cpu_grid.cpp and render_cpu_procedural.cpp only.
#define VDBM_EXTERN_TILES(F)                                                           \
    extern template SampleCounts renderCpuField<F>(const F&, const SceneView&, Image&, \
                                                   const ProgressFn&);
VDBM_FIELD_TYPES(VDBM_EXTERN_TILES)
#undef VDBM_EXTERN_TILES

}  // namespace vdbm
