// The closed set of density field kinds, and the one place that turns a runtime choice into a
// concrete type: `dispatchField` calls its functor with the field's own type, so a kernel or
// TBB loop instantiated from it contains only the code of the field the scene holds.
#pragma once

#include "density/grid.h"
#include "density/procedural.h"

#include <memory>
#include <stdexcept>
#include <vector>

namespace vdbm {

enum class FieldKind : uint8_t {
    ConstantBox,
    ConstantSphere,
    SphereCutout,
    Noise,
    LayeredFog,
    LinearRamp
};

/// One field of any kind. Only the member named by `kind` is meaningful.
struct FieldLeaf {
    FieldKind kind = FieldKind::ConstantBox;
    ConstantBox box;
    ConstantSphere sphere;
    SphereCutout cutout;
    NoiseCloud noise;
    LayeredFog fog;
    LinearRamp ramp;

    template <class F>
    VDBM_HOSTDEV auto visit(F&& f) const
    {
        switch (kind) {
            case FieldKind::ConstantSphere:
                return f(sphere);
            case FieldKind::SphereCutout:
                return f(cutout);
            case FieldKind::Noise:
                return f(noise);
            case FieldKind::LayeredFog:
                return f(fog);
            case FieldKind::LinearRamp:
                return f(ramp);
            case FieldKind::ConstantBox:
                break;
        }
        return f(box);
    }
    VDBM_HOSTDEV float operator()(Vec3 p) const
    {
        return visit([&](const auto& s) { return s(p); });
    }
    VDBM_HOSTDEV Bounds bounds() const
    {
        return visit([](const auto& s) { return s.bounds(); });
    }
    VDBM_HOSTDEV float maxDensity() const
    {
        return visit([](const auto& s) { return s.maxDensity(); });
    }
    VDBM_HOSTDEV bool clip(const Ray& r, float tmin, float tmax, Interval& out) const
    {
        return visit([&](const auto& s) { return s.clip(r, tmin, tmax, out); });
    }
};

/// Sum of several fields (composition): the kind is looked up per sample, the price of mixing.
struct FieldSum {
    static constexpr int kMaxLeaves = 8;
    FieldLeaf leaves[kMaxLeaves];
    int count = 0;

    VDBM_HOSTDEV float operator()(Vec3 p) const
    {
        float sum = 0.0f;
        for (int i = 0; i < count; ++i) sum += leaves[i].visit([&](const auto& s) { return s(p); });
        return sum;
    }
    VDBM_HOSTDEV Bounds bounds() const
    {
        Bounds b;
        for (int i = 0; i < count; ++i) b = b.merged(leaves[i].bounds());
        return b;
    }
    VDBM_HOSTDEV float maxDensity() const
    {
        float m = 0.0f;
        for (int i = 0; i < count; ++i) m += leaves[i].maxDensity();
        return m;
    }
    /// The hull of the leaves' intervals (gaps between them are marched through).
    VDBM_HOSTDEV bool clip(const Ray& r, float tmin, float tmax, Interval& out) const
    {
        bool hit = false;
        int first = -1, last = -1;
        for (int i = 0; i < count; ++i) {
            Interval seg;
            if (!leaves[i].clip(r, tmin, tmax, seg)) continue;
            if (!hit || seg.t0 < out.t0) {
                out.t0 = seg.t0;
                first = i;
                out.length = seg.length;
            }
            if (!hit || seg.t1 > out.t1) {
                out.t1 = seg.t1;
                last = i;
            }
            hit = true;
        }
        if (hit && first != last) out.length = out.t1 - out.t0;
        return hit;
    }
};

/// What a scene's density is, on the host: one or more procedural leaves (summed), or one grid.
struct DensitySpec {
    std::vector<FieldLeaf> leaves;
    bool hasGrid = false;
    GridField grid;                         ///< host pointers
    std::shared_ptr<const void> gridOwner;  ///< keeps the grid's buffer alive
};

/// Calls f(field) with the concrete field type: a single leaf as its own type, several as a sum.
template <class F>
decltype(auto) dispatchField(const DensitySpec& spec, F&& f)
{
    if (spec.hasGrid) {
        if (!spec.leaves.empty())
            throw std::invalid_argument("a grid cannot be summed with other fields");
        return f(spec.grid);
    }
    if (spec.leaves.empty()) throw std::invalid_argument("the scene has no density field");
    if (spec.leaves.size() == 1) return spec.leaves.front().visit(f);
    if (spec.leaves.size() > size_t(FieldSum::kMaxLeaves))
        throw std::invalid_argument("at most 8 density fields can be summed");
    FieldSum sum;
    for (const FieldLeaf& leaf : spec.leaves) sum.leaves[sum.count++] = leaf;
    return f(sum);
}

}  // namespace vdbm

namespace vdbm {

/// The per-thread view of a field that the integrator samples. Procedural fields are their own
/// sampler; grid fields return one holding a per-thread accessor.
template <class Field>
VDBM_HOSTDEV const Field& makeSampler(const Field& f)
{
    return f;
}

/// A density sampled along one ray by its parameter t. Procedural fields evaluate the world
/// point; grids (grid.h) march in index space.
template <class Density>
struct FieldRaySampler {
    const Density& density;
    Ray ray;
    VDBM_HOSTDEV float operator()(float t) const { return density(ray.at(t)); }
};

template <class Density>
VDBM_HOSTDEV FieldRaySampler<Density> alongRay(const Density& d, const Ray& r)
{
    return {d, r};
}

}  // namespace vdbm
