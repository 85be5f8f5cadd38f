// The CPU backend's tiles for grid fields (render_cpu_tiles.h).
#include "march/render_cpu_tiles.h"

namespace vdbm {

template SampleCounts renderCpuField<GridField>(const GridField&, const SceneView&, Image&,
                                                const ProgressFn&);
template SampleCounts renderCpuField<MeshBounded<GridField>>(const MeshBounded<GridField>&,
                                                             const SceneView&, Image&,
                                                             const ProgressFn&);

}  // namespace vdbm
