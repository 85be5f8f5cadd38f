// Binned SAH BVH build: 16 bins per axis over the centroid bounds, cost = traversal + triangles
// x area ratio, leaves of up to 4 triangles (more only where no split helps or the depth limit
// is reached). Large nodes bin in parallel and build their children as parallel tasks.
#include "mesh/mesh.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_invoke.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <atomic>
#include <cmath>

namespace vdbm {

namespace {

constexpr int kBins = 16;
constexpr int kLeafSize = 4;
constexpr int kMaxDepth = MeshBoundsView::kStack - 2;
constexpr size_t kParallelTasks = 1 << 14;  // nodes at least this large build children in parallel
constexpr size_t kParallelBins = 1 << 16;   // and at least this large bin in parallel
constexpr float kTraversalCost = 1.0f;

float area(const Bounds& b)
{
    const Vec3 d = b.hi - b.lo;
    return d.x < 0.0f ? 0.0f : 2.0f * (d.x * d.y + d.y * d.z + d.z * d.x);
}

Bounds empty() { return Bounds{Vec3(kInf), Vec3(-kInf)}; }

struct Bin {
    Bounds box = empty();
    uint32_t count = 0;
};

struct Binning {
    Bin bins[3][kBins];
    void add(const Binning& o)
    {
        for (int a = 0; a < 3; ++a)
            for (int b = 0; b < kBins; ++b) {
                bins[a][b].box = bins[a][b].box.merged(o.bins[a][b].box);
                bins[a][b].count += o.bins[a][b].count;
            }
    }
};

struct Builder {
    const std::vector<Bounds>& triBox;
    const std::vector<Vec3>& centroid;
    std::vector<uint32_t>& order;
    std::vector<BvhNode>& nodes;
    std::atomic<uint32_t> nodeCount{1};
    std::atomic<int> depth{0};

    void setBounds(BvhNode& n, const Bounds& b)
    {
        // Padded by a few ulps so float slab tests never cut off a hit on the box's face.
        for (int a = 0; a < 3; ++a) {
            const float pad = 4e-7f * std::max(std::fabs(b.lo[a]), std::fabs(b.hi[a])) + 1e-30f;
            n.lo[a] = b.lo[a] - pad;
            n.hi[a] = b.hi[a] + pad;
        }
    }

    void build(uint32_t nodeIndex, uint32_t first, uint32_t count, int level)
    {
        int d = depth.load();
        while (level > d && !depth.compare_exchange_weak(d, level)) {
        }
        Bounds box = empty(), cbox = empty();
        const auto span = [&](uint32_t b, uint32_t e, std::pair<Bounds, Bounds> acc) {
            for (uint32_t i = b; i < e; ++i) {
                acc.first = acc.first.merged(triBox[order[i]]);
                acc.second.lo = vmin(acc.second.lo, centroid[order[i]]);
                acc.second.hi = vmax(acc.second.hi, centroid[order[i]]);
            }
            return acc;
        };
        if (count >= kParallelBins) {
            const auto r = tbb::parallel_reduce(
                tbb::blocked_range<uint32_t>(first, first + count, 4096),
                std::pair<Bounds, Bounds>(empty(), empty()),
                [&](const tbb::blocked_range<uint32_t>& r, std::pair<Bounds, Bounds> acc) {
                    return span(r.begin(), r.end(), acc);
                },
                [](std::pair<Bounds, Bounds> a, const std::pair<Bounds, Bounds>& b) {
                    return std::make_pair(a.first.merged(b.first), a.second.merged(b.second));
                });
            box = r.first, cbox = r.second;
        } else {
            const auto r = span(first, first + count, {empty(), empty()});
            box = r.first, cbox = r.second;
        }
        BvhNode& node = nodes[nodeIndex];
        setBounds(node, box);
        const auto makeLeaf = [&]() {
            node.first = first;
            node.count = count;
        };
        if (count <= uint32_t(kLeafSize) || level >= kMaxDepth) return makeLeaf();

        // Bin centroids along each axis.
        const Vec3 ext = cbox.hi - cbox.lo;
        Vec3 scale;
        for (int a = 0; a < 3; ++a) scale[a] = ext[a] > 0.0f ? float(kBins) * 0.9999f / ext[a] : 0.0f;
        const auto binOf = [&](uint32_t tri, int a) {
            const int b = int((centroid[tri][a] - cbox.lo[a]) * scale[a]);
            return b < 0 ? 0 : (b >= kBins ? kBins - 1 : b);
        };
        const auto binSpan = [&](uint32_t b, uint32_t e, Binning acc) {
            for (uint32_t i = b; i < e; ++i) {
                const uint32_t t = order[i];
                for (int a = 0; a < 3; ++a) {
                    Bin& bin = acc.bins[a][binOf(t, a)];
                    bin.box = bin.box.merged(triBox[t]);
                    ++bin.count;
                }
            }
            return acc;
        };
        Binning binning;
        if (count >= kParallelBins)
            binning = tbb::parallel_reduce(
                tbb::blocked_range<uint32_t>(first, first + count, 4096), Binning{},
                [&](const tbb::blocked_range<uint32_t>& r, Binning acc) {
                    return binSpan(r.begin(), r.end(), acc);
                },
                [](Binning a, const Binning& b) {
                    a.add(b);
                    return a;
                });
        else
            binning = binSpan(first, first + count, Binning{});

        // The cheapest split plane over all axes: sweep prefix and suffix boxes.
        float bestCost = kInf;
        int bestAxis = -1, bestSplit = 0;
        for (int a = 0; a < 3; ++a) {
            if (scale[a] == 0.0f) continue;
            float rightArea[kBins];
            uint32_t rightCount[kBins];
            Bounds acc = empty();
            uint32_t n = 0;
            for (int b = kBins - 1; b > 0; --b) {
                acc = acc.merged(binning.bins[a][b].box);
                n += binning.bins[a][b].count;
                rightArea[b] = area(acc);
                rightCount[b] = n;
            }
            acc = empty();
            n = 0;
            for (int b = 0; b < kBins - 1; ++b) {
                acc = acc.merged(binning.bins[a][b].box);
                n += binning.bins[a][b].count;
                if (n == 0 || rightCount[b + 1] == 0) continue;
                const float cost = area(acc) * float(n) + rightArea[b + 1] * float(rightCount[b + 1]);
                if (cost < bestCost) {
                    bestCost = cost;
                    bestAxis = a;
                    bestSplit = b + 1;
                }
            }
        }
        const float leafCost = float(count);
        const float parentArea = area(box);
        uint32_t mid;
        if (bestAxis < 0) {
            // All centroids coincide: split by count so the tree stays shallow.
            mid = first + count / 2;
        } else {
            const float splitCost =
                kTraversalCost + (parentArea > 0.0f ? bestCost / parentArea : leafCost);
            if (splitCost >= leafCost && count <= 16) return makeLeaf();
            mid = uint32_t(std::partition(order.begin() + first, order.begin() + first + count,
                                          [&](uint32_t t) { return binOf(t, bestAxis) < bestSplit; }) -
                           order.begin());
            if (mid == first || mid == first + count) mid = first + count / 2;
        }
        const uint32_t left = nodeCount.fetch_add(2);
        node.first = left;
        node.count = 0;
        const uint32_t leftCount = mid - first, rightCount = count - leftCount;
        if (count >= kParallelTasks)
            tbb::parallel_invoke([&] { build(left, first, leftCount, level + 1); },
                                 [&] { build(left + 1, mid, rightCount, level + 1); });
        else {
            build(left, first, leftCount, level + 1);
            build(left + 1, mid, rightCount, level + 1);
        }
    }
};

}  // namespace

MeshBvh buildBvh(const TriangleMesh& mesh)
{
    const size_t n = mesh.triangleCount();
    if (n == 0) throw MeshError("cannot build a BVH of an empty mesh");
    if (n >= (size_t(1) << 31)) throw MeshError("a mesh of more than 2^31 triangles");
    std::vector<Bounds> triBox(n);
    std::vector<Vec3> centroid(n);
    std::vector<uint32_t> order(n);
    for (size_t t = 0; t < n; ++t) {
        const Vec3 a = mesh.vertices[mesh.indices[3 * t]], b = mesh.vertices[mesh.indices[3 * t + 1]],
                   c = mesh.vertices[mesh.indices[3 * t + 2]];
        triBox[t] = Bounds{vmin(a, vmin(b, c)), vmax(a, vmax(b, c))};
        centroid[t] = (triBox[t].lo + triBox[t].hi) * 0.5f;
        order[t] = uint32_t(t);
    }
    MeshBvh bvh;
    bvh.nodes.resize(2 * n);
    Builder builder{triBox, centroid, order, bvh.nodes};
    builder.build(0, 0, uint32_t(n), 0);
    bvh.nodes.resize(builder.nodeCount.load());
    bvh.nodes.shrink_to_fit();
    bvh.depth = builder.depth.load();
    bvh.verts.resize(9 * n);
    bvh.triIds = order;
    for (size_t i = 0; i < n; ++i)
        for (int k = 0; k < 3; ++k) {
            const Vec3 p = mesh.vertices[mesh.indices[3 * size_t(order[i]) + k]];
            bvh.verts[9 * i + 3 * k] = p.x;
            bvh.verts[9 * i + 3 * k + 1] = p.y;
            bvh.verts[9 * i + 3 * k + 2] = p.z;
        }
    return bvh;
}

MeshBoundsView MeshBvh::view() const
{
    MeshBoundsView v;
    v.nodes = nodes.data();
    v.verts = verts.data();
    v.triIds = triIds.data();
    v.nodeCount = uint32_t(nodes.size());
    v.triCount = uint32_t(triIds.size());
    if (!nodes.empty())
        v.box = Bounds{Vec3(nodes[0].lo[0], nodes[0].lo[1], nodes[0].lo[2]),
                       Vec3(nodes[0].hi[0], nodes[0].hi[1], nodes[0].hi[2])};
    return v;
}

}  // namespace vdbm
