// The CPU backend's tiles for procedural fields (render_cpu_tiles.h).
#include "march/render_cpu_tiles.h"

namespace vdbm {

template SampleCounts renderCpuField<NoiseCloud>(const NoiseCloud&, const SceneView&, Image&,
                                                 const ProgressFn&);
template SampleCounts renderCpuField<FieldLeaf>(const FieldLeaf&, const SceneView&, Image&,
                                                const ProgressFn&);
template SampleCounts renderCpuField<FieldSum>(const FieldSum&, const SceneView&, Image&,
                                               const ProgressFn&);
template SampleCounts renderCpuField<MeshBounded<FieldSum>>(const MeshBounded<FieldSum>&,
                                                            const SceneView&, Image&,
                                                            const ProgressFn&);

}  // namespace vdbm
