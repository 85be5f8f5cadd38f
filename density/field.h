// The closed set of density field kinds, and the one place that turns a runtime choice into a
// concrete type: `dispatchField` calls its functor with the field's own type, so a kernel or
// TBB loop instantiated from it contains only the code of the field the scene holds.
#pragma once

#include "density/grid.h"
#include "density/procedural.h"
#include "mesh/bvh.h"

#include <memory>
#include <stdexcept>
#include <utility>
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

/// The per-thread view of a field that the integrator samples. Procedural fields are their own
/// sampler; grid fields return a GridSampler (grid.h).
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
    /// Procedural fields bound their density by one number: one span, the whole ray.
    VDBM_HOSTDEV MajorantIterator majorants(float) const
    {
        return MajorantIterator(density.maxDensity());
    }
};

template <class Density>
VDBM_HOSTDEV FieldRaySampler<Density> alongRay(const Density& d, const Ray& r)
{
    return {d, r};
}

/// A field bounded by a closed mesh: zero outside it, and rays march only over the parts of
/// the field's segment that lie inside the mesh (integrator.h, forEachSegment).
template <class Field>
struct MeshBounded {
    Field field;
    MeshBoundsView mesh;

    VDBM_HOSTDEV Bounds bounds() const { return field.bounds().intersected(mesh.box); }
    VDBM_HOSTDEV float maxDensity() const { return field.maxDensity(); }
};

/// The per-thread view of a MeshBounded field: the inner field's sampler (a reference for
/// procedural fields, a grid accessor for grids) and the mesh. It has no clip(): rays take the
/// inner field's segment and the mesh's inside intervals within it (forEachSegment).
template <class Field>
struct MeshBoundedSampler {
    using Inner = decltype(makeSampler(std::declval<const Field&>()));
    Inner inner;
    const MeshBoundsView& mesh;

    /// Density at a point: the inner field's inside the mesh (crossing parity along +x), else 0.
    /// Point queries cost a traversal; the integrator samples along rays instead.
    VDBM_HOSTDEV float operator()(Vec3 p) const
    {
        const ShearedRay r(Ray{p, Vec3(1.0f, 0.0f, 0.0f)});
        return (mesh.crossingsAfter(r, 0.0f) & 1u) ? inner(p) : 0.0f;
    }
};

template <class Field>
VDBM_HOSTDEV MeshBoundedSampler<Field> makeSampler(const MeshBounded<Field>& f)
{
    return MeshBoundedSampler<Field>{makeSampler(f.field), f.mesh};
}

/// Along a ray, inside an interval, a bounded field is its inner field.
template <class Field>
VDBM_HOSTDEV auto alongRay(const MeshBoundedSampler<Field>& s, const Ray& r)
{
    return alongRay(s.inner, r);
}

template <class D>
struct IsMeshBounded : std::false_type {
};
template <class Field>
struct IsMeshBounded<MeshBoundedSampler<Field>> : std::true_type {
};

/// The sum of 1 to 8 leaves; throws std::invalid_argument for none or more.
inline FieldSum sumOfLeaves(const std::vector<FieldLeaf>& leaves)
{
    if (leaves.empty()) throw std::invalid_argument("the scene has no density field");
    if (leaves.size() > size_t(FieldSum::kMaxLeaves))
        throw std::invalid_argument("at most 8 density fields can be summed");
    FieldSum sum;
    for (const FieldLeaf& leaf : leaves) sum.leaves[sum.count++] = leaf;
    return sum;
}

/// What a scene's density is, on the host: one or more procedural leaves (summed), or one grid;
/// optionally bounded by a mesh.
struct DensitySpec {
    std::vector<FieldLeaf> leaves;
    bool hasGrid = false;
    GridField grid;                         ///< host pointers
    std::shared_ptr<const void> gridOwner;  ///< keeps the grid's buffer alive
    bool hasBounds = false;
    MeshBoundsView bounds;                    ///< host pointers
    std::shared_ptr<const void> boundsOwner;  ///< keeps the BVH alive
};

/// Calls f(field) with the field's type as both backends render it: a grid; a noise cloud as its
/// own type (the procedural kind that costs most a sample); any other single procedural leaf
/// as a FieldLeaf (its kind switched per sample: one kernel for the cheap kinds); several
/// leaves as a sum; and a mesh-bounded grid or sum. `grid` and `bounds` are the views to
/// render with: the spec's own (host memory) or their device copies. Throws
/// std::invalid_argument for a grid summed with other fields.
template <class F>
decltype(auto) dispatchField(const DensitySpec& spec, const GridField& grid,
                             const MeshBoundsView& bounds, F&& f)
{
    if (spec.hasGrid && !spec.leaves.empty())
        throw std::invalid_argument("a grid cannot be summed with other fields");
    if (spec.hasBounds) {
        if (spec.hasGrid) return f(MeshBounded<GridField>{grid, bounds});
        return f(MeshBounded<FieldSum>{sumOfLeaves(spec.leaves), bounds});
    }
    if (spec.hasGrid) return f(grid);
    if (spec.leaves.size() == 1) {
        if (spec.leaves[0].kind == FieldKind::Noise) return f(spec.leaves[0].noise);
        return f(spec.leaves[0]);
    }
    return f(sumOfLeaves(spec.leaves));
}

/// Every type dispatchField yields, as X(type) once each: the backends declare and instantiate
/// their per-field code from this list.
#define VDBM_FIELD_TYPES(X) \
    X(GridField)            \
    X(MeshBounded<GridField>) X(NoiseCloud) X(FieldLeaf) X(FieldSum) X(MeshBounded<FieldSum>)

/// dispatchField with the spec's own (host) grid and bounds.
template <class F>
decltype(auto) dispatchField(const DensitySpec& spec, F&& f)
{
    return dispatchField(spec, spec.grid, spec.bounds, std::forward<F>(f));
}

}  // namespace vdbm
