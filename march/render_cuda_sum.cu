// The CUDA kernels for a FieldSum field (render_kernel.cuh).
#include "march/render_kernel.cuh"

namespace vdbm {

template KernelInfo launchRender<FieldSum>(const FieldSum&, const RenderLaunch&);

}  // namespace vdbm
