// The CUDA backend's entry points in a build without CUDA.
#include "march/render.h"

#include <stdexcept>

namespace vdbm {

CudaDevice probeCuda()
{
    CudaDevice d;
    d.reason = "this build has no CUDA backend (configure with VDBMARCH_CUDA=ON and nvcc)";
    return d;
}

double measureCudaBandwidth() { return 0.0; }

RenderStats renderCuda(const DensitySpec&, const RenderJob&, Image&, ShadowStrategy,
                       const ProgressFn&)
{
    throw std::runtime_error(probeCuda().reason);
}

}  // namespace vdbm
