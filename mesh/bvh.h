// Triangle BVH for mesh-bounded media: the layout both sides read, watertight ray/triangle
// intersection, and traversal (VDBM_HOSTDEV: the same code on the CPU and in kernels).
//
// Layout: one contiguous array of 32-byte nodes (AABB + two 32-bit fields), children of an
// interior node stored side by side, leaves naming a run of triangles; triangle vertices are
// stored in leaf order (9 floats each) beside the original triangle ids.
//
// Intersection: Woop, Benthin and Wald, "Watertight Ray/Triangle Intersection" (JCGT 2013).
// The ray is sheared so it runs along +z; a triangle is hit when the 2D edge functions U, V, W
// of its sheared vertices at the origin share a sign. An edge shared by two triangles gets
// exactly negated edge functions in the two, and the signs are exact (double precision where
// float gives 0), so a ray through an edge or a vertex never misses. Where an edge function is
// exactly 0 (the ray passes through the edge itself) a tie rule on the edge's direction gives
// the point to exactly one of the two triangles: neither missed nor counted twice.
//
// Inside intervals: a closed mesh is crossed an even number of times, so the parity of the
// crossings after t says whether t is inside. Crossings are visited in (t, triangle id) order by
// repeated "next hit after" queries, so coincident hits (t equal) are each counted once.
#pragma once

#include "core/math.h"

#include <cstdint>

namespace vdbm {

struct BvhNode {
    float lo[3], hi[3];
    uint32_t
        first;  ///< interior: index of the left child (right = first + 1); leaf: first triangle
    uint32_t count;  ///< triangles in a leaf; 0 for an interior node
};
static_assert(sizeof(BvhNode) == 32, "BVH nodes are 32 bytes");

/// A hit: parameter t along the ray and the original triangle id.
struct MeshHit {
    float t = kInf;
    uint32_t tri = 0xffffffffu;
};

/// Order of crossings along a ray: by t, ties by triangle id.
VDBM_HOSTDEV VDBM_FORCEINLINE bool hitBefore(float ta, uint32_t ia, float tb, uint32_t ib)
{
    return ta < tb || (ta == tb && ia < ib);
}

/// The ray's shear, computed once per ray (Woop et al., section 3).
struct ShearedRay {
    Vec3 origin;
    int kx, ky, kz;
    float sx, sy, sz;
    Vec3 invDir;

    VDBM_HOSTDEV explicit ShearedRay(const Ray& r) : origin(r.origin)
    {
        const float ax = fabsf(r.dir.x), ay = fabsf(r.dir.y), az = fabsf(r.dir.z);
        kz = ax > ay ? (ax > az ? 0 : 2) : (ay > az ? 1 : 2);
        kx = kz == 2 ? 0 : kz + 1;
        ky = kx == 2 ? 0 : kx + 1;
        if (r.dir[kz] < 0.0f) {
            const int s = kx;
            kx = ky;
            ky = s;
        }
        sx = r.dir[kx] / r.dir[kz];
        sy = r.dir[ky] / r.dir[kz];
        sz = 1.0f / r.dir[kz];
        invDir = Vec3(1.0f / r.dir.x, 1.0f / r.dir.y, 1.0f / r.dir.z);
    }
};

/// Whether the exactly-zero edge function of the edge from a to b (sheared 2D coordinates,
/// orientation sign s of the triangle) owns the points on it. Opposite directions get opposite
/// answers, so of two triangles sharing the edge exactly one does.
VDBM_HOSTDEV VDBM_FORCEINLINE bool ownsEdge(float ax, float ay, float bx, float by, float s)
{
    const float dx = (bx - ax) * s, dy = (by - ay) * s;
    return dy > 0.0f || (dy == 0.0f && dx > 0.0f);
}

/// Watertight intersection of the sheared ray with triangle (a, b, c); t in (tmin, tmax].
VDBM_HOSTDEV inline bool intersectTriangle(const ShearedRay& r, const float* v, float tmin,
                                           float tmax, float& tHit)
{
    const Vec3 a = Vec3(v[0], v[1], v[2]) - r.origin;
    const Vec3 b = Vec3(v[3], v[4], v[5]) - r.origin;
    const Vec3 c = Vec3(v[6], v[7], v[8]) - r.origin;
    const float ax = a[r.kx] - r.sx * a[r.kz], ay = a[r.ky] - r.sy * a[r.kz];
    const float bx = b[r.kx] - r.sx * b[r.kz], by = b[r.ky] - r.sy * b[r.kz];
    const float cx = c[r.kx] - r.sx * c[r.kz], cy = c[r.ky] - r.sy * c[r.kz];
    float u = cx * by - cy * bx;
    float w2 = ax * cy - ay * cx;  // V
    float w = bx * ay - by * ax;
    // A float result of exactly 0 may hide the sign; the products are exact in double.
    if (u == 0.0f || w2 == 0.0f || w == 0.0f) {
        u = float(double(cx) * double(by) - double(cy) * double(bx));
        w2 = float(double(ax) * double(cy) - double(ay) * double(cx));
        w = float(double(bx) * double(ay) - double(by) * double(ax));
    }
    if ((u < 0.0f || w2 < 0.0f || w < 0.0f) && (u > 0.0f || w2 > 0.0f || w > 0.0f)) return false;
    const float det = u + w2 + w;
    if (det == 0.0f) return false;
    const float s = det > 0.0f ? 1.0f : -1.0f;
    // Edge functions: U of edge c->b, V of a->c, W of b->a.
    if (u == 0.0f && !ownsEdge(cx, cy, bx, by, s)) return false;
    if (w2 == 0.0f && !ownsEdge(ax, ay, cx, cy, s)) return false;
    if (w == 0.0f && !ownsEdge(bx, by, ax, ay, s)) return false;
    const float az = r.sz * a[r.kz], bz = r.sz * b[r.kz], cz = r.sz * c[r.kz];
    const float t = (u * az + w2 * bz + w * cz) / det;
    if (!(t > tmin && t <= tmax)) return false;
    tHit = t;
    return true;
}

/// A BVH and its triangles, wherever they live (host or device memory).
struct MeshBoundsView {
    const BvhNode* nodes = nullptr;
    const float* verts = nullptr;      ///< 9 floats per triangle, in leaf order
    const uint32_t* triIds = nullptr;  ///< original triangle id of each leaf-order triangle
    uint32_t nodeCount = 0, triCount = 0;
    Bounds box;  ///< the mesh's bounds

    static constexpr int kStack = 64;

    /// Slab test against node n; the entry and exit parameters of the ray.
    VDBM_HOSTDEV VDBM_FORCEINLINE bool hitsNode(const ShearedRay& r, const BvhNode& n, float tmin,
                                                float tmax, float& tEnter) const
    {
        float t0 = tmin, t1 = tmax;
        for (int a = 0; a < 3; ++a) {
            float tn = (n.lo[a] - r.origin[a]) * r.invDir[a];
            float tf = (n.hi[a] - r.origin[a]) * r.invDir[a];
            if (tn > tf) {
                const float s = tn;
                tn = tf;
                tf = s;
            }
            // fmaxf/fminf drop the NaN of 0 * inf (ray in a slab's plane, parallel to it).
            t0 = fmaxf(t0, tn);
            t1 = fminf(t1, tf);
        }
        tEnter = t0;
        // Slack for the rounding of these t and of the triangles' own t: a hit exactly at the
        // query's bound (a tie at a shared vertex) must not be cut off with its box.
        return t0 <= t1 + 1e-5f * (fabsf(t0) + fabsf(t1));
    }

    /// Calls f(leafTriangleIndex) for every triangle in leaves the ray [tmin, tmax] reaches,
    /// near leaves first; f returns the new tmax (to prune farther nodes).
    template <class F>
    VDBM_HOSTDEV void traverse(const ShearedRay& r, float tmin, float tmax, F&& f) const
    {
        if (nodeCount == 0) return;
        uint32_t stack[kStack];
        int top = 0;
        uint32_t node = 0;
        float enter;
        if (!hitsNode(r, nodes[0], tmin, tmax, enter)) return;
        for (;;) {
            const BvhNode& n = nodes[node];
            if (n.count > 0) {
                for (uint32_t i = 0; i < n.count; ++i) tmax = f(n.first + i, tmax);
            } else {
                float e0, e1;
                const bool h0 = hitsNode(r, nodes[n.first], tmin, tmax, e0);
                const bool h1 = hitsNode(r, nodes[n.first + 1], tmin, tmax, e1);
                if (h0 && h1) {
                    const bool nearFirst = e0 <= e1;
                    // Deeper than the stack cannot happen for builds of our depth limit.
                    if (top < kStack) stack[top++] = n.first + (nearFirst ? 1 : 0);
                    node = n.first + (nearFirst ? 0 : 1);
                    continue;
                }
                if (h0 || h1) {
                    node = n.first + (h0 ? 0 : 1);
                    continue;
                }
            }
            // Pop, dropping nodes the pruned tmax no longer reaches.
            bool found = false;
            while (top > 0) {
                node = stack[--top];
                if (hitsNode(r, nodes[node], tmin, tmax, enter)) {
                    found = true;
                    break;
                }
            }
            if (!found) return;
        }
    }

    /// The first crossing after (tAfter, idAfter) in (t, id) order, with t <= tmax.
    VDBM_HOSTDEV bool nextHit(const ShearedRay& r, float tAfter, uint32_t idAfter, float tmax,
                              MeshHit& hit) const
    {
        MeshHit best;
        best.t = tmax;
        bool any = false;
        // Candidates at t == tAfter are allowed (ties broken by id): the triangle test takes no
        // lower bound, the (t, id) order below decides, and hitsNode's slack keeps their boxes.
        traverse(r, tAfter, tmax, [&](uint32_t i, float tm) {
            float t;
            if (!intersectTriangle(r, verts + 9 * size_t(i), -kInf, tm, t)) return tm;
            const uint32_t id = triIds[i];
            if (!hitBefore(tAfter, idAfter, t, id)) return tm;  // not after the last crossing
            if (!any || hitBefore(t, id, best.t, best.tri)) {
                best.t = t;
                best.tri = id;
                any = true;
            }
            return best.t;
        });
        if (any) hit = best;
        return any;
    }

    /// Number of crossings with t > tmin.
    VDBM_HOSTDEV uint32_t crossingsAfter(const ShearedRay& r, float tmin) const
    {
        uint32_t n = 0;
        traverse(r, tmin, kInf, [&](uint32_t i, float tm) {
            float t;
            if (intersectTriangle(r, verts + 9 * size_t(i), tmin, tm, t)) ++n;
            return tm;
        });
        return n;
    }

    /// Calls f(Interval) for each part of the ray with t in [tmin, tmax] inside the mesh, in
    /// order; f returns false to stop. Zero-length parts are skipped.
    template <class F>
    VDBM_HOSTDEV void insideIntervals(const Ray& ray, float tmin, float tmax, F&& f) const
    {
        Interval box;
        if (!clipRay(ray, this->box, tmin, tmax, box)) return;
        tmax = fminf(tmax, box.t1);  // nothing is inside past the mesh's bounds
        const ShearedRay r(ray);
        bool inside = (crossingsAfter(r, tmin) & 1u) != 0;
        float t = tmin, start = tmin;
        uint32_t id = 0xffffffffu;
        MeshHit h;
        while (nextHit(r, t, id, tmax, h)) {
            if (inside && h.t > start && !f(makeInterval(start, h.t))) return;
            inside = !inside;
            start = t = h.t;
            id = h.tri;
        }
        if (inside && tmax > start) f(makeInterval(start, tmax));
    }
};

}  // namespace vdbm
