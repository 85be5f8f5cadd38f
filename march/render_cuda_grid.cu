// The CUDA kernels for a GridField field (render_kernel.cuh).
#include "march/render_kernel.cuh"

namespace vdbm {

template KernelInfo launchRender<GridField>(const GridField&, const RenderLaunch&);

}  // namespace vdbm
