// The CUDA backend's lane policies: how the G lanes of a group (a segment of a warp) that walk
// one pixel's primary ray share its in-scattering (integrator.h, Inscatter policies). Device
// code only; the physics they call is integrator.h's.
#pragma once

#include "march/integrator.h"

#include <type_traits>

namespace vdbm {

/// Adds v over the G lanes of this lane's group (`mask`): every lane of it ends with the sum.
template <int G>
__device__ VDBM_FORCEINLINE void groupSum(unsigned mask, Vec3& v)
{
#pragma unroll
    for (int offset = G / 2; offset > 0; offset /= 2) {
        v.x += __shfl_xor_sync(mask, v.x, offset, G);
        v.y += __shfl_xor_sync(mask, v.y, offset, G);
        v.z += __shfl_xor_sync(mask, v.z, offset, G);
    }
}

/// The shuffle mask of the group of G lanes that this thread belongs to.
template <int G>
__device__ unsigned groupMask()
{
    const unsigned warpLane = threadIdx.x & 31u;
    return (G == 32 ? 0xffffffffu : ((1u << G) - 1u)) << (warpLane & ~unsigned(G - 1));
}

/// `per-light`: lane `lane` of a group of G takes lights lane, lane + G, ...; the group's sums
/// are added with shuffles, so every lane of the group holds the total and the primary march
/// stays the same on all of them.
template <int G>
struct PerLightInscatter : InlineInscatter {
    unsigned mask = 0xffffffffu;
    template <Attenuation A, Estimator E = Estimator::March, class Density>
    __device__ Vec3 operator()(const Density& density, const SceneView& s, Vec3 x, Vec3 rayDir,
                               uint32_t key, uint64_t& samples) const
    {
        Vec3 sum = InlineInscatter::operator()<A, E>(density, s, x, rayDir, key, samples);
        groupSum<G>(mask, sum);
        return sum;
    }
};

/// `per-step`: the G lanes of a group walk the same primary ray, sample for sample, and deal
/// its lit steps out: the group's c-th lit step goes to lane c % G, which keeps the step's
/// position, key and weight. When each lane holds one, the G lanes march their steps' shadow
/// rays (toward every light) at once. At the ray's end the lanes still holding a step march
/// theirs, and the group adds its lanes' radiance with shuffles, so that every lane holds the
/// ray's total. The samples are inline's; only the order of the radiance sum differs.
///
/// The group also reads the primary ray G samples at a time: asked for index i outside the G
/// it holds, lane k reads index i + k (the position inline computes for it), and each index's
/// value comes from its lane by a shuffle. The walk's reads are then in flight together and not
/// repeated on every lane; values the walk skips past are read and dropped (the counts stay
/// inline's: samples the walk takes).
template <int G>
struct PerStepInscatter : InlineInscatter {
    static constexpr bool kDealsSteps = true;
    unsigned mask = 0xffffffffu;
    int lane = 0;
    int held = 0;  ///< lit steps dealt since the group last marched: lanes [0, held) hold one
    Vec3 x{0.0f}, weight{0.0f};
    uint32_t key = 0;
    // The G samples held: indices [base, base + G) of the steps of length dt from t0.
    int base = 0;
    float baseT0 = kInf, baseDt = 0.0f, read = 0.0f;

    template <class Along>
    __device__ float sample(const Along& along, int i, int n, float t0, float dt, float u)
    {
        if (t0 != baseT0 || dt != baseDt || i < base || i >= base + G) {
            base = i;
            baseT0 = t0;
            baseDt = dt;
            const int k = i + lane;
            read = k < n ? along(t0 + (float(k) + u) * dt) : 0.0f;
        }
        return __shfl_sync(mask, read, i - base, G);
    }

    template <Attenuation A, Estimator E, class Density>
    __device__ void addStep(const Density& density, const SceneView& s, Vec3 at, Vec3 rayDir,
                            uint32_t stepKey, Vec3 stepWeight, Vec3& radiance, uint64_t& samples)
    {
        if (held == lane) {
            x = at;
            key = stepKey;
            weight = stepWeight;
        }
        if (++held == G) {
            radiance +=
                weight * InlineInscatter::operator()<A, E>(density, s, x, rayDir, key, samples);
            held = 0;
        }
    }

    template <Attenuation A, Estimator E, class Density>
    __device__ void endRay(const Density& density, const SceneView& s, Vec3 rayDir, Vec3& radiance,
                           uint64_t& samples)
    {
        if (lane < held)
            radiance +=
                weight * InlineInscatter::operator()<A, E>(density, s, x, rayDir, key, samples);
        held = 0;
        groupSum<G>(mask, radiance);
    }
};

/// What the G lanes of a pixel share: its lights (per-light) or its lit steps (per-step).
enum class LaneWork : uint8_t { Lights, Steps };

/// The policy of a kernel with G lanes a pixel: per-light's or per-step's for G > 1, else the
/// scene's own (Scene: InlineInscatter, or NoInscatter without lights).
template <int G, LaneWork W, class Scene>
using LanePolicy = std::conditional_t<
    (G == 1), Scene,
    std::conditional_t<W == LaneWork::Steps, PerStepInscatter<G>, PerLightInscatter<G>>>;

/// Lane `lane`'s policy in its group.
template <int G, LaneWork W, class Scene>
__device__ LanePolicy<G, W, Scene> lanePolicy(int lane)
{
    LanePolicy<G, W, Scene> p{};
    if constexpr (G > 1) {
        p.mask = groupMask<G>();
        if constexpr (W == LaneWork::Steps) {
            p.lane = lane;
        } else {
            p.first = lane;
            p.stride = G;
        }
    }
    return p;
}

}  // namespace vdbm
