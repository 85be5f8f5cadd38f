// The CUDA kernels for a NoiseCloud field (render_kernel.cuh).
#include "march/render_kernel.cuh"

namespace vdbm {

template KernelInfo launchRender<NoiseCloud>(const NoiseCloud&, const RenderLaunch&);

}  // namespace vdbm
