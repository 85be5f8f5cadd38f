// The CUDA backend's entry points in a build without CUDA.
#include "march/attenuation_bench.h"
#include "march/render.h"

#include <stdexcept>

namespace vdbm {

CudaDevice probeCuda()
{
    CudaDevice d;
    d.reason = "this build has no CUDA backend (configure with VDBMARCH_CUDA=ON and nvcc)";
    return d;
}

int selectCudaDevice(int) { return -1; }

CudaMemory cudaMemory() { return {}; }

double measureCudaBandwidth() { return 0.0; }

std::vector<AttenuationResult> benchAttenuationCuda(const std::vector<int>&,
                                                    const std::vector<double>&, std::string& why)
{
    why = probeCuda().reason;
    return {};
}

CudaUpload uploadCuda(const DensitySpec&, const RenderJob&)
{
    throw std::runtime_error(probeCuda().reason);
}

RenderStats renderCuda(const DensitySpec&, const RenderJob&, Image&, ShadowStrategy,
                       const ProgressFn&, const CudaUpload*)
{
    throw std::runtime_error(probeCuda().reason);
}

}  // namespace vdbm
