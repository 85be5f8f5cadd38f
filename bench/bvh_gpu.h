// The BVH benchmark's device half: closest-hit queries over a batch of rays in one kernel.
#pragma once

#include "mesh/bvh.h"

#include <string>
#include <vector>

namespace vdbm {

struct GpuBvhTiming {
    bool ran = false;
    std::string why;          ///< when !ran
    double seconds = 0.0;     ///< kernel time for all rays (best of 3)
    uint64_t hits = 0;        ///< rays that hit
    std::vector<float> t;     ///< first-hit t per ray (kInf: miss), for the parity check
};

/// Uploads the BVH, traces every ray for its first crossing after t = 0 on the device.
GpuBvhTiming gpuFirstHits(const MeshBoundsView& host, const std::vector<Ray>& rays);

}  // namespace vdbm
