// The CUDA backend's launch interface: what render_cuda.cu hands the kernels of a field type
// and what it gets back. The kernels themselves (render_kernel.cuh) are instantiated once per
// field type, each in its own translation unit (render_cuda_*.cu); the declarations below keep
// every other unit from instantiating them again.
#pragma once

#include "march/render.h"

#include <cuda_runtime.h>

namespace vdbm {

/// Threads per block of the render kernels.
constexpr int kRenderBlock = 128;

/// Whether the CUDA kernels render an emitting medium with estimator E and attenuation A: the
/// tracking estimators and the path tracer (no attenuation arithmetic), and the marches with
/// the optical-depth variant; the other variants' emitting kernels would double the binary.
constexpr bool cudaRendersEmission(Estimator e, Attenuation a)
{
    return isTracking(e) || e == Estimator::Path || a == Attenuation::OpticalDepth;
}

/// Why an emitting medium marched with another attenuation variant is refused on the GPU.
inline constexpr const char* kCudaEmissionAttenuation =
    "the CUDA backend renders emission with the optical-depth attenuation only (the default): "
    "pass --attenuation optical-depth, or --backend cpu";

/// What the compiler and the occupancy calculator say of a kernel (device 0).
struct KernelInfo {
    int registers = 0, localBytes = 0;
    double occupancy = 0.0;  ///< resident threads per SM / the SM's maximum
};

/// One frame's launches: the view (device pointers), the plan, and where results go.
struct RenderLaunch {
    SceneView view;
    ShadowPlan plan;
    float4* frame = nullptr;                 ///< width * height pixels, rows top to bottom
    unsigned long long* counters = nullptr;  ///< [0] primary, [1] shadow samples
    const ProgressFn* progress = nullptr;
};

/// Launches the frame's kernels for a field of type Field (device pointers); returns the
/// kernel's compiler and occupancy figures. Defined for the types dispatchField yields.
template <class Field>
KernelInfo launchRender(const Field& field, const RenderLaunch& launch);

/// What the compiler and the occupancy calculator say of `kernel` (device 0), launched in blocks
/// of kRenderBlock threads.
KernelInfo queryKernel(const void* kernel);

#define VDBM_EXTERN_LAUNCH(F) \
    extern template KernelInfo launchRender<F>(const F&, const RenderLaunch&);
VDBM_FIELD_TYPES(VDBM_EXTERN_LAUNCH)
#undef VDBM_EXTERN_LAUNCH

}  // namespace vdbm
