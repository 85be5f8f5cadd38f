// The CUDA kernels for a MeshBounded<GridField> field (render_kernel.cuh).
#include "march/render_kernel.cuh"

namespace vdbm {

template KernelInfo launchRender<MeshBounded<GridField>>(const MeshBounded<GridField>&,
                                                         const RenderLaunch&);

}  // namespace vdbm
