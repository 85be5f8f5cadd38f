// The BVH benchmark's device half in a build without CUDA.
#include "bench/bvh_gpu.h"

namespace vdbm {

GpuBvhTiming gpuFirstHits(const MeshBoundsView&, const std::vector<Ray>&)
{
    GpuBvhTiming r;
    r.why = "this build has no CUDA backend";
    return r;
}

}  // namespace vdbm
