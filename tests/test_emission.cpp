// Emission: the blackbody's colour against the Planckian locus and its table, the emitting slab's
// closed form for every estimator, uniform and varying in space (the scene keys: test_scene.cpp).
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

/// The temperature emitter's table lookup against Planck's law computed directly, over the whole
/// range up to the hottest temperature: within 0.15% wherever the radiance is above 1e-3 of the
/// hottest's, within 1e-3 of the hottest's luminance everywhere, never negative, and the
/// hottest itself exact.
TEST(Blackbody, TableLookupFollowsPlanck)
{
    FieldLeaf ramp;
    ramp.kind = FieldKind::LinearRamp;
    ramp.ramp = LinearRamp{Bounds{Vec3(0.0f), Vec3(1.0f)}, 0.0f, Vec3(1, 0, 0)};
    for (float hottest : {800.0f, 1500.0f, 3000.0f, 6500.0f, 20000.0f}) {
        RenderJob job;
        job.emitter = temperatureEmitter(ramp, hottest, 0.0f);
        ASSERT_EQ(job.emitter.hottest, hottest);
        const SceneView view = makeSceneView(job, nullptr);
        const double top = blackbodyXyz(hottest).y;
        double worstRelative = 0.0, worstAbsolute = 0.0;
        for (int i = 0; i <= 4000; ++i) {
            const float x = float(i) / 4000.0f;
            const double kelvin = double(hottest) * x;
            const double ratio = blackbodyXyz(kelvin).y / top;
            const Vec3 exact = blackbodyColor(kelvin) * float(ratio);
            const Vec3 got = view.emitter(Vec3(x, 0.5f, 0.5f));
            for (int c = 0; c < 3; ++c) {
                ASSERT_GE(got[c], 0.0f) << kelvin << " K";
                worstAbsolute = std::max(worstAbsolute, std::fabs(double(got[c]) - exact[c]));
                if (ratio > 1e-3 && exact[c] > 1e-3f * maxComponent(exact))
                    worstRelative = std::max(worstRelative, std::fabs(got[c] / exact[c] - 1.0));
            }
        }
        EXPECT_LT(worstRelative, 1.5e-3) << "hottest " << hottest << " K";
        EXPECT_LT(worstAbsolute, 1e-3) << "hottest " << hottest << " K";
        const Vec3 top3 = view.emitter(Vec3(1.0f, 0.5f, 0.5f)), c = blackbodyColor(hottest);
        for (int k = 0; k < 3; ++k) EXPECT_NEAR(top3[k], c[k], 1e-6f * maxComponent(c));
    }
    EXPECT_THROW(temperatureEmitter(ramp, 400.0f, 0.0f), std::invalid_argument);
    EXPECT_THROW(temperatureEmitter(ramp, 0.0f, 1000.0f), std::invalid_argument);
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
                    const test::ChannelMean m = test::channelMean(image, c);
                    const double tolerance = isTracking(e) ? 4.0 * m.stderr_ + 1e-6 : 2e-6 * exact;
                    EXPECT_NEAR(m.mean, exact, tolerance)
                        << estimatorName(e) << " sigma_t=" << sigmaT << " albedo=" << albedo
                        << " channel " << c;
                    if (isTracking(e) && albedo == 0.0f && sigmaT == 2.0f) {
                        EXPECT_GT(m.stderr_, 0.0) << estimatorName(e) << ": no noise at all?";
                    }
                }
            }
        }
    }
}

/// An emission field along the ray: a slab of thickness D, extinction k, albedo a, whose
/// emission grows linearly with depth s into it, L_e(s) = L_e (p + q s) (an emission field),
/// seen along its normal without lights:
///   L = (1 - a) L_e [p (1 - e^(-kD)) + q (1 - e^(-kD) (1 + kD)) / k],
/// for every estimator and the path transport (one bounce, no environment: no emitted light
/// scatters in): the march to its O(dt^2) step bias, tracking and paths within their noise.
TEST(Emission, EmissionFieldMatchesClosedFormForEveryEstimator)
{
    const float D = 0.8f, p = 0.5f, q = 2.0f;
    const Vec3 Le(2.0f, 1.0f, 0.5f);
    DensitySpec spec;
    spec.leaves.push_back(FieldLeaf{});
    spec.leaves[0].kind = FieldKind::ConstantBox;
    spec.leaves[0].box = ConstantBox{Bounds{Vec3(-50, -50, -D), Vec3(50, 50, 0)}, 1.0f};
    FieldLeaf ramp;  // p + q s, s = -z the depth below the slab's top face
    ramp.kind = FieldKind::LinearRamp;
    ramp.ramp = LinearRamp{Bounds{Vec3(-50, -50, -1), Vec3(50, 50, 1)}, p, Vec3(0, 0, -q)};
    for (float k : {0.1f, 2.0f}) {
        for (float albedo : {0.0f, 0.6f}) {
            RenderJob job = test::slabJob(k, albedo, 0.0f, 8, 8);
            job.lights.clear();
            job.medium.emission = Le;
            job.emitter = fieldEmitter(ramp);
            const double e = std::exp(-double(k) * D);
            const double share =
                (1.0 - albedo) * (p * (1.0 - e) + q * (1.0 - e * (1.0 + k * D)) / k);
            for (int which = 0; which < 5; ++which) {
                const bool path = which == 4;
                job.march.estimator = path ? Estimator::March : Estimator(which);
                job.march.transport = path ? Transport::Path : Transport::Single;
                job.march.steps = 256;
                job.march.stepDepth = 0.005f;
                const bool noisy = path || isTracking(job.march.estimator);
                job.march.spp = noisy ? 64 : 1;
                const std::string what =
                    (path ? std::string("path") : estimatorName(job.march.estimator)) +
                    " k=" + std::to_string(k) + " albedo=" + std::to_string(albedo);
                Image image;
                renderCpu(spec, job, image, {}, 1);
                for (int c = 0; c < 3; ++c) {
                    const double exact = share * Le[c];
                    const test::ChannelMean m = test::channelMean(image, c);
                    EXPECT_NEAR(m.mean, exact, noisy ? 4.0 * m.stderr_ + 1e-6 : 1e-4 * exact)
                        << what << " channel " << c;
                }
            }
        }
    }
}

/// A temperature field that is one temperature everywhere emits as that temperature's uniform
/// emission does: the blackbody colour (luminance 1) times the intensity.
TEST(Emission, ConstantTemperatureFieldIsUniformBlackbodyEmission)
{
    DensitySpec spec = test::noiseCloud();
    FieldLeaf box;
    box.kind = FieldKind::ConstantBox;
    box.box = ConstantBox{Bounds{Vec3(-2.0f), Vec3(2.0f)}, 1.0f};
    RenderJob uniform = test::slabJob(3.0f, 0.5f, 1.0f, 16, 16);
    uniform.camera.frameWidth = 2.6f;
    uniform.medium.emission = blackbodyColor(1800.0) * 0.7f;
    RenderJob field = uniform;
    field.medium.emission = Vec3(0.7f);
    field.emitter = temperatureEmitter(box, 1800.0f, 0.0f);
    Image a, b;
    renderCpu(spec, uniform, a, {}, 1);
    renderCpu(spec, field, b, {}, 1);
    double total = 0.0;
    for (size_t i = 0; i < a.rgba.size(); ++i) {
        EXPECT_NEAR(b.rgba[i], a.rgba[i], 1e-6f * std::max(1.0f, a.rgba[i])) << i;
        total += a.rgba[i];
    }
    EXPECT_GT(total, 1.0);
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
