// What a render's timed warps (renderCuda's `warps`, WarpTime) say of where its kernel time
// went: how full the SMs were over the kernels' span, how long the last warps ran after most had
// ended, and what a warp's time costs per sample of its busiest lane. The benchmark's warp table
// (vdbmarch_bench --warp-table) prints these; tests/test_warp_stats.cpp checks them on made-up
// warps whose answers are known.
#pragma once

#include "march/render.h"

#include <algorithm>
#include <cstdint>
#include <map>
#include <utility>
#include <vector>

namespace vdbm {
namespace bench {

struct WarpSummary {
    size_t warps = 0;         ///< warps timed (a start and an end recorded)
    int sms = 0;              ///< SMs they ran on
    uint64_t firstStartNs = 0;  ///< the first warp's start (the clock's own origin)
    double spanNs = 0;        ///< first warp's start to last warp's end
    int mostResident = 0;     ///< the most warps resident at once on one SM
    double meanResident = 0;  ///< warps resident per SM, averaged over the span
    /// meanResident / mostResident: 1 when every SM held as many warps as it ever did for the
    /// whole span; what is missing is SM time left idle (the drain, a slow start).
    double fill = 0;
    double lastStartAt = 0;  ///< when the last warp started, a fraction of the span
    double endedAt50 = 0, endedAt90 = 0, endedAt99 = 0;  ///< when that share had ended, likewise
    double medianNs = 0, p90Ns = 0, longestNs = 0;       ///< warp durations
    /// The longest warp: its share of the span, and when it started (a share of the span). A
    /// share near 1 with a start near 0: the frame lasts as long as that one warp.
    double longestShare = 0, longestStartAt = 0;
    double cyclesPerNs = 0;  ///< the SMs' clock: all cycles over all durations (GHz)
    /// Least squares of a warp's duration on its busiest lane's samples: ns = fixed + perSample x.
    double fixedNs = 0, perSampleNs = 0;
};

/// The value below which `share` of the sorted, non-empty `v` lies (nearest rank).
inline double quantile(const std::vector<double>& v, double share)
{
    const size_t i = size_t(share * double(v.size() - 1) + 0.5);
    return v[std::min(i, v.size() - 1)];
}

/// Whether a warp's record holds a time: an end was written (0: never) and it is not before the
/// start. The summary and the warp table's per-warp rows count the same warps.
inline bool timedWarp(const WarpTime& w) { return w.endNs != 0 && w.endNs >= w.startNs; }

inline WarpSummary summarizeWarps(const std::vector<WarpTime>& all)
{
    WarpSummary s;
    std::vector<const WarpTime*> warps;
    for (const WarpTime& w : all)
        if (timedWarp(w)) warps.push_back(&w);
    s.warps = warps.size();
    if (warps.empty()) return s;
    uint64_t t0 = warps[0]->startNs, t1 = warps[0]->endNs, lastStart = warps[0]->startNs;
    for (const WarpTime* w : warps) {
        t0 = std::min(t0, w->startNs);
        t1 = std::max(t1, w->endNs);
        lastStart = std::max(lastStart, w->startNs);
    }
    s.firstStartNs = t0;
    s.spanNs = double(t1 - t0);
    const double span = std::max(1.0, s.spanNs);
    s.lastStartAt = double(lastStart - t0) / span;

    // Resident warps per SM: +1 at a start, -1 at an end (ends first where they coincide).
    std::map<uint32_t, std::vector<std::pair<uint64_t, int>>> events;
    std::vector<double> durations, ends;
    double busyNs = 0, cycles = 0;
    const WarpTime* longest = warps[0];
    double sx = 0, sy = 0, sxx = 0, sxy = 0;
    for (const WarpTime* w : warps) {
        events[w->sm].push_back({w->startNs, +1});
        events[w->sm].push_back({w->endNs, -1});
        const double d = double(w->endNs - w->startNs);
        if (w->endNs - w->startNs > longest->endNs - longest->startNs) longest = w;
        durations.push_back(d);
        ends.push_back(double(w->endNs - t0) / span);
        busyNs += d;
        cycles += double(w->cycles);
        const double x = double(w->busiestLane);
        sx += x;
        sy += d;
        sxx += x * x;
        sxy += x * d;
    }
    s.sms = int(events.size());
    for (auto& [sm, ev] : events) {
        std::sort(ev.begin(), ev.end());
        int resident = 0;
        for (const auto& e : ev) s.mostResident = std::max(s.mostResident, resident += e.second);
    }
    s.meanResident = busyNs / (double(s.sms) * span);
    s.fill = s.mostResident > 0 ? s.meanResident / s.mostResident : 0.0;
    std::sort(ends.begin(), ends.end());
    std::sort(durations.begin(), durations.end());
    s.endedAt50 = quantile(ends, 0.50);
    s.endedAt90 = quantile(ends, 0.90);
    s.endedAt99 = quantile(ends, 0.99);
    s.medianNs = quantile(durations, 0.50);
    s.p90Ns = quantile(durations, 0.90);
    s.longestNs = durations.back();
    s.longestShare = s.longestNs / span;
    s.longestStartAt = double(longest->startNs - t0) / span;
    s.cyclesPerNs = busyNs > 0 ? cycles / busyNs : 0.0;
    const double n = double(warps.size()), den = n * sxx - sx * sx;
    if (den > 0) {
        s.perSampleNs = (n * sxy - sx * sy) / den;
        s.fixedNs = (sy - s.perSampleNs * sx) / n;
    }
    return s;
}

}  // namespace bench
}  // namespace vdbm
