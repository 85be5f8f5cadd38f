// Emission: the blackbody's colour against the Planckian locus, the emitting slab's closed form
// for every estimator (the scene keys: test_scene.cpp).
#include "core/blackbody.h"
#include "march/render.h"
#include "test_util.h"

#include <gtest/gtest.h>

#include <cmath>

namespace vdbm {
namespace {

/// Chromaticities of the Planckian locus in CIE 1931 xy, as published (to 4 digits) for the
/// 1931 standard observer.
TEST(Blackbody, ChromaticityFollowsThePlanckianLocus)
{
    struct Point {
        double kelvin, x, y;
    };
    for (const Point p :
         {Point{1000, 0.6528, 0.3444}, Point{3000, 0.4369, 0.4041}, Point{6500, 0.3135, 0.3236}}) {
        const Vec3 xyz = blackbodyXyz(p.kelvin);
        const double sum = double(xyz.x) + xyz.y + xyz.z;
        EXPECT_NEAR(xyz.x / sum, p.x, 1e-3) << p.kelvin << " K";
        EXPECT_NEAR(xyz.y / sum, p.y, 1e-3) << p.kelvin << " K";
    }
}

/// Luminance grows with temperature (Stefan-Boltzmann and more: the peak moves into the
/// visible); the colours have luminance 1 and turn from red to blue.
TEST(Blackbody, HotterIsBrighterAndBluer)
{
    double lastY = 0.0, lastBlueOverRed = 0.0;
    for (double kelvin = 800; kelvin <= 12000; kelvin *= 1.25) {
        const Vec3 xyz = blackbodyXyz(kelvin);
        EXPECT_GT(xyz.y, lastY) << kelvin;
        lastY = xyz.y;
        const Vec3 rgb = blackbodyColor(kelvin);
        EXPECT_GE(minComponent(rgb), 0.0f) << kelvin;
        EXPECT_NEAR(0.2126729f * rgb.x + 0.7151522f * rgb.y + 0.0721750f * rgb.z, 1.0f, 1e-5f)
            << kelvin;
        const double blueOverRed = rgb.z / rgb.x;
        EXPECT_GE(blueOverRed, lastBlueOverRed) << kelvin;
        lastBlueOverRed = blueOverRed;
    }
    EXPECT_GT(blackbodyColor(1500).x, 2.0f * blackbodyColor(1500).y);  // a fire is orange-red
    EXPECT_EQ(blackbodyXyz(0.0).y, 0.0f);
}

/// An emitting slab of thickness D, extinction sigma_t and albedo a, no lights, seen along its
/// normal: L = (1 - a) L_e (1 - exp(-sigma_t D)), the march exactly (every step's share is
/// exact in a homogeneous medium), tracking within its noise.
TEST(Emission, EmittingSlabMatchesClosedFormForEveryEstimator)
{
    const float D = 0.8f;
    const Vec3 Le(2.0f, 1.0f, 0.5f);
    DensitySpec spec;
    spec.leaves.push_back(FieldLeaf{});
    spec.leaves[0].kind = FieldKind::ConstantBox;
    spec.leaves[0].box = ConstantBox{Bounds{Vec3(-50, -50, -D), Vec3(50, 50, 0)}, 1.0f};
    for (float sigmaT : {0.1f, 2.0f}) {
        for (float albedo : {0.0f, 0.6f}) {
            RenderJob job = test::slabJob(sigmaT, albedo, 0.0f, 8, 8);
            job.lights.clear();
            job.medium.emission = Le;
            const double share = (1.0 - albedo) * (1.0 - std::exp(-double(sigmaT) * D));
            for (Estimator e :
                 {Estimator::March, Estimator::Adaptive, Estimator::Ratio, Estimator::Delta}) {
                job.march.estimator = e;
                job.march.steps = 64;
                job.march.spp = isTracking(e) ? 64 : 1;
                Image image;
                renderCpu(spec, job, image, {}, 1);
                for (int c = 0; c < 3; ++c) {
                    const double exact = share * Le[c];
                    double sum = 0.0, sum2 = 0.0;
                    const int n = job.width * job.height;
                    for (int p = 0; p < n; ++p) {
                        sum += image.rgba[p * 4 + c];
                        sum2 += double(image.rgba[p * 4 + c]) * image.rgba[p * 4 + c];
                    }
                    const double mean = sum / n;
                    const double stderr_ = std::sqrt(std::max(0.0, sum2 / n - mean * mean) / n);
                    const double tolerance = isTracking(e) ? 4.0 * stderr_ + 1e-6 : 2e-6 * exact;
                    EXPECT_NEAR(mean, exact, tolerance) << estimatorName(e) << " sigma_t=" << sigmaT
                                                        << " albedo=" << albedo << " channel " << c;
                    if (isTracking(e) && albedo == 0.0f && sigmaT == 2.0f) {
                        EXPECT_GT(stderr_, 0.0) << estimatorName(e) << ": no noise at all?";
                    }
                }
            }
        }
    }
}

/// Emission adds to the light a lit medium scatters: the sum of the two renders.
TEST(Emission, AddsToInScatteredLight)
{
    DensitySpec spec;
    spec.leaves.push_back(FieldLeaf{});
    spec.leaves[0].kind = FieldKind::ConstantBox;
    spec.leaves[0].box = ConstantBox{Bounds{Vec3(-50, -50, -1), Vec3(50, 50, 0)}, 1.0f};
    RenderJob lit = test::slabJob(1.5f, 0.5f, 3.0f, 4, 4);
    Image scattered, emitted, both;
    renderCpu(spec, lit, scattered, {}, 1);
    RenderJob glow = lit;
    glow.lights.clear();
    glow.medium.emission = Vec3(0.7f);
    renderCpu(spec, glow, emitted, {}, 1);
    RenderJob all = lit;
    all.medium.emission = Vec3(0.7f);
    renderCpu(spec, all, both, {}, 1);
    ASSERT_GT(emitted.rgba[0], 0.0f);
    for (size_t i = 0; i < both.rgba.size(); ++i) {
        if (i % 4 == 3) {
            EXPECT_EQ(both.rgba[i], scattered.rgba[i]);  // alpha is 1 - T either way
        } else {
            EXPECT_NEAR(both.rgba[i], scattered.rgba[i] + emitted.rgba[i], 1e-6f);
        }
    }
}

/// No lanes for an emitting medium: the GPU's per-step and per-light kernels carry no emission.
TEST(Emission, ShadowLanesAreNotPlannedForAnEmittingMedium)
{
    DensitySpec spec;
    RenderJob job = test::slabJob(1.0f, 0.5f, 1.0f, 64, 64);
    for (int l = 0; l < 7; ++l) job.lights.push_back(job.lights[0]);
    job.medium.emission = Vec3(1.0f);
    const ShadowPlan plan = planShadows(spec, job, ShadowStrategy::PerLight, 132);
    EXPECT_EQ(plan.strategy, ShadowStrategy::Inline);
    ASSERT_NE(plan.fallback, nullptr);
    EXPECT_STREQ(plan.fallback, "per-light is built for media that do not emit");
    EXPECT_EQ(planShadows(spec, job, ShadowStrategy::Auto, 132).strategy, ShadowStrategy::Inline);
}

}  // namespace
}  // namespace vdbm
