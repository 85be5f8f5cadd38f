// The CUDA kernels for a MeshBounded<FieldSum> field (render_kernel.cuh).
#include "march/render_kernel.cuh"

namespace vdbm {

template KernelInfo launchRender<MeshBounded<FieldSum>>(const MeshBounded<FieldSum>&,
                                                        const RenderLaunch&);

}  // namespace vdbm
