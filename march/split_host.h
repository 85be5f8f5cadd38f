// The split strategy's lanes on the host, one after another (render_cuda.cu's SplitLanes runs
// them side by side on the device): for the CPU's test of the split and the warp model.
#pragma once

#include "march/integrator.h"

#include <vector>

namespace vdbm {

/// The light policy of lane `lane` of `lanes`: it reads every lane's first-pass chunks, as the
/// group does together, marches its range, and leaves its part's result in *part (when given)
/// for joinSplit.
struct SplitLaneOnHost : AllLights {
    static constexpr bool kSplitsRay = true;
    int lane = 0, lanes = 8;
    SplitLane* part = nullptr;

    template <class Along>
    SplitRange split(const Along& along, const SceneView& s, float t0, float dt, float u,
                     int n) const
    {
        std::vector<SplitChunk> chunks(size_t(lanes) * kSplitChunksPerLane);
        for (int k = 0; k < lanes; ++k)
            readSplitChunks(along, t0, dt, u, n, s.march.minDensity, splitLitCost(s), k, lanes,
                            chunks.data());
        return planSplit(chunks.data(), lanes, n, lane);
    }

    void joinLanes(Vec3& radiance, Vec3& transmittance, bool cut, uint64_t& primary,
                   uint64_t& shadow) const
    {
        if (part) *part = SplitLane{radiance, transmittance, cut, primary, shadow};
    }
};

}  // namespace vdbm
