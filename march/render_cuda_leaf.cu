// The CUDA kernels for a FieldLeaf field (render_kernel.cuh).
#include "march/render_kernel.cuh"

namespace vdbm {

template KernelInfo launchRender<FieldLeaf>(const FieldLeaf&, const RenderLaunch&);

}  // namespace vdbm
