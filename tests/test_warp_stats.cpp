// The warp table's summary (bench/warp_stats.h) on made-up warps whose answers follow by hand.
#include "bench/warp_stats.h"

#include <gtest/gtest.h>

#include <vector>

namespace vdbm {
namespace {

WarpTime warp(uint32_t sm, uint64_t start, uint64_t end, uint32_t busiest = 0)
{
    WarpTime w;
    w.sm = sm;
    w.startNs = start;
    w.endNs = end;
    w.cycles = 3 * (end - start) / 2;  // a 1.5 GHz clock
    w.busiestLane = busiest;
    w.samples = 32 * uint64_t(busiest);
    return w;
}

// Two SMs, each holding two warps from 1000 to 1100 ns and two more from 1100 to 1200: full the
// whole span, the last warps starting half way through it.
TEST(WarpStats, FullSmsFillOne)
{
    std::vector<WarpTime> w;
    for (uint32_t sm : {0u, 1u})
        for (uint64_t t : {1000u, 1000u, 1100u, 1100u}) w.push_back(warp(sm, t, t + 100));
    const bench::WarpSummary s = bench::summarizeWarps(w);
    EXPECT_EQ(s.warps, 8u);
    EXPECT_EQ(s.sms, 2);
    EXPECT_EQ(s.firstStartNs, 1000u);
    EXPECT_DOUBLE_EQ(s.spanNs, 200.0);
    EXPECT_EQ(s.mostResident, 2);  // an end and a start at 1100 do not overlap
    EXPECT_DOUBLE_EQ(s.meanResident, 2.0);
    EXPECT_DOUBLE_EQ(s.fill, 1.0);
    EXPECT_DOUBLE_EQ(s.lastStartAt, 0.5);
    EXPECT_DOUBLE_EQ(s.endedAt50, 1.0);  // nearest rank of 8: the fifth end, at 1200
    EXPECT_DOUBLE_EQ(s.longestNs, 100.0);
    EXPECT_DOUBLE_EQ(s.longestShare, 0.5);
    EXPECT_DOUBLE_EQ(s.longestStartAt, 0.0);  // the first of the equally long
    EXPECT_DOUBLE_EQ(s.cyclesPerNs, 1.5);
}

// One SM, two warps starting together, one three times as long: the SM is half idle for the
// last two thirds of the span, so it holds 4/3 warps on average of the 2 it held.
TEST(WarpStats, TailWarpLeavesTheSmIdle)
{
    const std::vector<WarpTime> w = {warp(5, 0 + 1, 100 + 1), warp(5, 0 + 1, 300 + 1)};
    const bench::WarpSummary s = bench::summarizeWarps(w);
    EXPECT_EQ(s.sms, 1);
    EXPECT_DOUBLE_EQ(s.spanNs, 300.0);
    EXPECT_EQ(s.mostResident, 2);
    EXPECT_DOUBLE_EQ(s.meanResident, 400.0 / 300.0);
    EXPECT_DOUBLE_EQ(s.fill, 2.0 / 3.0);
    EXPECT_DOUBLE_EQ(s.longestNs, 300.0);
    EXPECT_DOUBLE_EQ(s.longestShare, 1.0);  // the frame is this one warp
    EXPECT_DOUBLE_EQ(s.longestStartAt, 0.0);
    EXPECT_DOUBLE_EQ(s.endedAt99, 1.0);
}

// A long warp that starts late: it ends the span, and its start says so.
TEST(WarpStats, LateLongWarpIsSeenStartingLate)
{
    const std::vector<WarpTime> w = {warp(0, 100, 200), warp(0, 100, 200), warp(1, 150, 400)};
    const bench::WarpSummary s = bench::summarizeWarps(w);
    EXPECT_DOUBLE_EQ(s.spanNs, 300.0);
    EXPECT_DOUBLE_EQ(s.longestShare, 250.0 / 300.0);
    EXPECT_DOUBLE_EQ(s.longestStartAt, 50.0 / 300.0);
    EXPECT_DOUBLE_EQ(s.lastStartAt, 50.0 / 300.0);
}

// Durations 50 + 2 x busiest lane's samples: the fit gives both parts back.
TEST(WarpStats, FitSplitsFixedAndPerSampleTime)
{
    std::vector<WarpTime> w;
    for (uint32_t n : {10u, 40u, 70u, 300u}) w.push_back(warp(0, 1000, 1000 + 50 + 2 * n, n));
    const bench::WarpSummary s = bench::summarizeWarps(w);
    EXPECT_NEAR(s.fixedNs, 50.0, 1e-9);
    EXPECT_NEAR(s.perSampleNs, 2.0, 1e-12);
}

// Slots the kernels never wrote (all zero) are not warps.
TEST(WarpStats, UnwrittenSlotsAreLeftOut)
{
    std::vector<WarpTime> w(3);
    w.push_back(warp(1, 500, 600));
    const bench::WarpSummary s = bench::summarizeWarps(w);
    EXPECT_EQ(s.warps, 1u);
    EXPECT_DOUBLE_EQ(s.spanNs, 100.0);
    EXPECT_DOUBLE_EQ(s.fill, 1.0);
    EXPECT_EQ(bench::summarizeWarps({}).warps, 0u);
}

// An end before its start (a clock read out of order) is no time either; the first start is
// the timed warps' own, so the per-warp rows measured from it cannot wrap below zero.
TEST(WarpStats, BackwardsWarpIsNotTimed)
{
    const std::vector<WarpTime> w = {warp(0, 300, 400), warp(0, 200, 150)};
    EXPECT_TRUE(bench::timedWarp(w[0]));
    EXPECT_FALSE(bench::timedWarp(w[1]));
    EXPECT_FALSE(bench::timedWarp(WarpTime{}));
    const bench::WarpSummary s = bench::summarizeWarps(w);
    EXPECT_EQ(s.warps, 1u);
    EXPECT_EQ(s.firstStartNs, 300u);
}

}  // namespace
}  // namespace vdbm
