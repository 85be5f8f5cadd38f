// Estimators (march/tracking.h): ratio and delta tracking are unbiased, so their means over many
// keys must match closed forms (or a converged march) within a few standard errors; the adaptive
// march converges as its step depth shrinks. Each random sequence is fixed (hashed keys): a
// test either passes or fails for good.
#include "march/render.h"
#include "test_util.h"
#include "volume/volume.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

namespace vdbm {
namespace {

/// Mean and standard error of a sample.
struct MeanSe {
    double mean = 0.0, se = 0.0, sd = 0.0;
};

MeanSe meanSe(const std::vector<double>& v)
{
    double sum = 0.0, sum2 = 0.0;
    for (double x : v) sum += x, sum2 += x * x;
    const double n = double(v.size());
    MeanSe r;
    r.mean = sum / n;
    r.sd = std::sqrt(std::max(0.0, (sum2 - sum * sum / n) / (n - 1.0)));
    r.se = r.sd / std::sqrt(n);
    return r;
}

/// Transmittance estimates of one ray by estimator E, one per key.
template <Estimator E, class Density>
std::vector<double> trackedTransmittance(const Density& density, const SceneView& s, const Ray& ray,
                                         int keys, int channel = 0, uint64_t* samples = nullptr)
{
    std::vector<double> out;
    for (int k = 0; k < keys; ++k) {
        const RaySample r = trackRay<Attenuation::Incremental, E>(
            density, s, ray, pixelKey(k, 7, 0, 11u), NoInscatter{});
        out.push_back(r.transmittance[channel]);
        if (samples) *samples += r.primarySamples;
    }
    return out;
}

/// rho = a + b t along the ray (LinearRamp): T = exp(-sigma_t (a L + b L^2 / 2)), per channel,
/// for ratio tracking (also in colour: one weight per channel) and delta tracking; ratio
/// tracking has the smaller variance, as it should.
TEST(Estimators, TrackingMatchesTheLinearRampClosedForm)
{
    const Bounds box{Vec3(-1.0f), Vec3(1.0f)};
    const LinearRamp ramp{box, 0.6f, Vec3(0.2f, 0.5f, -0.3f)};  // 0 < rho <= 1.6 in the box
    const Ray ray{Vec3(-3.0f, -2.5f, 0.2f), normalize(Vec3(1.0f, 0.9f, 0.1f))};
    Interval seg;
    ASSERT_TRUE(clipRay(ray, box, 0.0f, kInf, seg));
    const double L = seg.length;
    const Vec3 p0 = ray.at(seg.t0);
    const double a = ramp.offset + dot(ramp.gradient, p0), b = dot(ramp.gradient, ray.dir);
    const double depth = a * L + b * L * L / 2.0;  // per unit sigma_t
    ASSERT_GT(b * L, 0.3);                         // the density changes along the ray
    SceneView s = test::transmittanceView(1, Vec3(0.5f, 1.2f, 2.5f));
    const int keys = 40000;
    for (int c = 0; c < 3; ++c) {
        const double exact = std::exp(-double(s.medium.sigmaT()[c]) * depth);
        const MeanSe r = meanSe(trackedTransmittance<Estimator::Ratio>(ramp, s, ray, keys, c));
        EXPECT_NEAR(r.mean, exact, 4.0 * r.se) << "ratio, channel " << c << ", T " << exact;
        EXPECT_GT(r.se, 0.0);
    }
    s = test::transmittanceView(1, Vec3(1.2f));
    const double exact = std::exp(-1.2 * depth);
    const MeanSe ratio = meanSe(trackedTransmittance<Estimator::Ratio>(ramp, s, ray, keys));
    const MeanSe delta = meanSe(trackedTransmittance<Estimator::Delta>(ramp, s, ray, keys));
    EXPECT_NEAR(ratio.mean, exact, 4.0 * ratio.se);
    EXPECT_NEAR(delta.mean, exact, 4.0 * delta.se);
    // Delta tracking's estimate is 0 or 1: its variance is T (1 - T).
    EXPECT_NEAR(delta.sd * delta.sd, exact * (1.0 - exact), 0.01);
    EXPECT_LT(ratio.sd, 0.8 * delta.sd);
}

/// Homogeneous box with the majorant equal to the density: the first tentative collision is a
/// real one for both estimators, T = exp(-sigma_t L) in the mean, and far from the origin too.
TEST(Estimators, HomogeneousChordInTheMeanNearAndFar)
{
    for (const float offset : {0.0f, 1e5f}) {
        const Bounds box{Vec3(offset - 1.0f), Vec3(offset + 1.0f)};
        const ConstantBox field{box, 0.7f};
        const Ray ray{Vec3(offset - 4.0f, offset + 0.3f, offset - 0.2f), Vec3(1.0f, 0.0f, 0.0f)};
        const SceneView s = test::transmittanceView(1, Vec3(1.0f));
        const double exact = std::exp(-0.7 * 2.0);
        for (const MeanSe& r :
             {meanSe(trackedTransmittance<Estimator::Ratio>(field, s, ray, 20000)),
              meanSe(trackedTransmittance<Estimator::Delta>(field, s, ray, 20000))})
            EXPECT_NEAR(r.mean, exact, 4.0 * r.se) << "offset " << offset;
    }
}

/// On the cloud grid, with the majorant cells (a DDA over 8-voxel cells), the tracked means of
/// random rays match a converged march (double-precision pow, 20000 steps) within 4.5 standard
/// errors; with one global majorant (skipping off) they match as well but take more samples.
TEST(Estimators, TrackingOnTheCloudGridMatchesAConvergedMarch)
{
    const auto grid = loadGrid(std::string(VDBMARCH_DATA) + "/grids/cloud.vdb");
    const GridField local = makeGridField(*grid, 1.0f, true);
    const GridField global = makeGridField(*grid, 1.0f, false);
    const GridSampler sl(local), sg(global);
    SceneView s = test::transmittanceView(20000, Vec3(2.0f));
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> u(-0.3f, 0.3f);
    const Bounds b = local.worldBox;
    const Vec3 centre = (b.lo + b.hi) * 0.5f;
    uint64_t localSamples = 0, globalSamples = 0;
    int tested = 0;
    for (int k = 0; k < 24; ++k) {
        const Vec3 dir = test::randomUnit(rng);
        const Vec3 through = centre + (b.hi - b.lo) * Vec3(u(rng), u(rng), u(rng));
        const Ray ray{through - dir * 10.0f * length(b.hi - b.lo), dir};
        const double ref = marchRay<Attenuation::Pow>(sl, s, ray, 1u).transmittance.x;
        if (ref > 0.995) continue;  // nearly empty rays say little
        ++tested;
        for (const bool delta : {false, true}) {
            const MeanSe r = meanSe(
                delta ? trackedTransmittance<Estimator::Delta>(sl, s, ray, 3000, 0, &localSamples)
                      : trackedTransmittance<Estimator::Ratio>(sl, s, ray, 3000, 0, &localSamples));
            EXPECT_NEAR(r.mean, ref, 4.5 * r.se + 1e-4)
                << "ray " << k << (delta ? " delta" : " ratio");
        }
        const MeanSe g =
            meanSe(trackedTransmittance<Estimator::Ratio>(sg, s, ray, 3000, 0, &globalSamples));
        EXPECT_NEAR(g.mean, ref, 4.5 * g.se + 1e-4) << "ray " << k << " global majorant";
    }
    EXPECT_GE(tested, 12);
    // Local majorants: ratio and delta together took fewer samples than ratio alone with one.
    EXPECT_LT(localSamples, globalSamples);
}

/// Single scattering in a homogeneous slab (design.md's closed form), rendered with a majorant
/// four times the density (a second, unseen box raises the sum's bound): the image mean of the
/// radiance and of alpha match the closed form within 4 standard errors of the pixel values.
TEST(Estimators, SingleScatteringSlabInTheMean)
{
    const float D = 0.8f, albedo = 0.7f, E = 3.0f, density = 0.5f, sigmaT = 2.0f;
    DensitySpec spec;
    spec.leaves.resize(2);
    spec.leaves[0].kind = FieldKind::ConstantBox;
    spec.leaves[0].box =
        ConstantBox{Bounds{Vec3(-50.0f, -50.0f, -D), Vec3(50.0f, 50.0f, 0.0f)}, density};
    spec.leaves[1].kind = FieldKind::ConstantBox;
    spec.leaves[1].box = ConstantBox{Bounds{Vec3(60.0f), Vec3(61.0f)}, 1.5f};
    RenderJob job = test::slabJob(sigmaT, albedo, E, 24, 24);
    job.march.spp = 16;
    const double tau = sigmaT * density * D;
    const double exactL = E * albedo / (4.0 * M_PI) * (1.0 - std::exp(-2.0 * tau)) / 2.0;
    const double exactAlpha = 1.0 - std::exp(-tau);
    for (const Estimator e : {Estimator::Ratio, Estimator::Delta}) {
        job.march.estimator = e;
        Image image;
        const RenderStats st = renderCpu(spec, job, image, {}, 1);
        std::vector<double> L, alpha;
        for (int p = 0; p < job.width * job.height; ++p) {
            ASSERT_TRUE(std::isfinite(image.rgba[p * 4]));
            L.push_back(image.rgba[p * 4]);
            alpha.push_back(image.rgba[p * 4 + 3]);
        }
        const MeanSe l = meanSe(L), a = meanSe(alpha);
        EXPECT_NEAR(l.mean, exactL, 4.0 * l.se) << estimatorName(e) << " radiance";
        EXPECT_NEAR(a.mean, exactAlpha, 4.0 * a.se) << estimatorName(e) << " alpha";
        EXPECT_GT(st.shadowSamples, 0u);
    }
}

/// The adaptive march: on the slab it meets the closed form as the march does; on the cloud
/// grid its transmittance error falls as the step depth shrinks, and it never samples where the
/// majorant is zero.
TEST(Estimators, AdaptiveStepsConverge)
{
    ConstantBox slab{Bounds{Vec3(-50.0f, -50.0f, -0.8f), Vec3(50.0f, 50.0f, 0.0f)}, 1.0f};
    SceneView s = test::transmittanceView(1, Vec3(3.0f));
    s.march.estimator = Estimator::Adaptive;
    s.march.stepDepth = 0.01f;
    const Ray down{Vec3(0.1f, 0.2f, 5.0f), Vec3(0.0f, 0.0f, -1.0f)};
    const RaySample r = marchRay<Attenuation::OpticalDepth, Estimator::Adaptive>(slab, s, down, 1u);
    EXPECT_NEAR(r.transmittance.x, std::exp(-3.0 * 0.8), 1e-5);
    EXPECT_EQ(r.primarySamples, uint64_t(std::ceil(3.0 * 0.8 / 0.01)));

    const auto grid = loadGrid(std::string(VDBMARCH_DATA) + "/grids/cloud.vdb");
    const GridField field = makeGridField(*grid, 1.0f, true);
    const GridSampler sampler(field);
    SceneView ref = test::transmittanceView(20000, Vec3(8.0f));
    std::mt19937 rng(9);
    const Bounds b = field.worldBox;
    const Vec3 centre = (b.lo + b.hi) * 0.5f;
    std::vector<Ray> rays;
    std::vector<double> refs;
    for (int k = 0; k < 40; ++k) {
        const Vec3 dir = test::randomUnit(rng);
        rays.push_back(Ray{centre - dir * 10.0f * length(b.hi - b.lo), dir});
        refs.push_back(marchRay<Attenuation::Pow>(sampler, ref, rays.back(), 1u).transmittance.x);
    }
    SceneView ad = ref;
    ad.march.estimator = Estimator::Adaptive;
    double previous = 1.0;
    for (const float depth : {0.8f, 0.2f, 0.05f, 0.0125f}) {
        ad.march.stepDepth = depth;
        double worst = 0.0;
        for (size_t k = 0; k < rays.size(); ++k) {
            const RaySample a =
                marchRay<Attenuation::OpticalDepth, Estimator::Adaptive>(sampler, ad, rays[k], 1u);
            worst = std::max(worst, std::abs(double(a.transmittance.x) - refs[k]));
        }
        EXPECT_LT(worst, previous) << "step depth " << depth;
        previous = worst;
    }
    EXPECT_LT(previous, 2e-3);
    // A ray that passes beside the grid's content: every majorant on it is 0, no sample.
    const Ray beside{b.lo - Vec3(1.0f, 0.0f, 0.0f), Vec3(0.0f, 0.0f, 1.0f)};
    EXPECT_EQ((marchRay<Attenuation::OpticalDepth, Estimator::Adaptive>(sampler, ad, beside, 1u)
                   .primarySamples),
              0u);
}

/// Past float underflow (optical depth 1e4) both trackers give T = 0 and finite radiance.
TEST(Estimators, HugeOpticalDepthIsOpaqueAndFinite)
{
    const LinearRamp ramp{Bounds{Vec3(-1.0f), Vec3(1.0f)}, 1.0f, Vec3(0.0f, 0.0f, 0.5f)};
    SceneView s = test::transmittanceView(1, Vec3(5000.0f));
    const Light light{LightType::Directional, Vec3(0, 1, 0), Vec3(), Vec3(1.0f), 1.0f};
    s.lights = &light;
    s.lightCount = 1;
    s.march.shadowSteps = 1;
    const Ray ray{Vec3(0.1f, 0.0f, -5.0f), Vec3(0.0f, 0.0f, 1.0f)};
    for (uint32_t key = 0; key < 200; ++key) {
        const RaySample a = trackRay<Attenuation::Incremental, Estimator::Ratio>(ramp, s, ray, key);
        const RaySample b = trackRay<Attenuation::Incremental, Estimator::Delta>(ramp, s, ray, key);
        ASSERT_EQ(a.transmittance.x, 0.0f);
        ASSERT_EQ(b.transmittance.x, 0.0f);
        ASSERT_TRUE(std::isfinite(a.radiance.x) && a.radiance.x >= 0.0f);
        ASSERT_TRUE(std::isfinite(b.radiance.x) && b.radiance.x >= 0.0f);
    }
}

TEST(Estimators, JobsTheyCannotRenderAreRefused)
{
    DensitySpec spec;
    spec.leaves.push_back(FieldLeaf{});
    spec.leaves[0].box = ConstantBox{Bounds{Vec3(-1.0f), Vec3(1.0f)}, 1.0f};
    Image image;
    const auto message = [&](const RenderJob& job) -> std::string {
        try {
            renderCpu(spec, job, image);
        } catch (const std::invalid_argument& e) {
            return e.what();
        }
        return "(rendered)";
    };
    RenderJob job;
    job.width = job.height = 4;
    job.march.estimator = Estimator::Delta;
    job.medium.sigmaS = Vec3(1.0f, 2.0f, 3.0f);
    EXPECT_NE(message(job).find("grey medium"), std::string::npos);
    job.march.estimator = Estimator::Ratio;
    EXPECT_EQ(message(job), "(rendered)");
    job.march.cutoff = 0.01f;
    EXPECT_NE(message(job).find("no cutoff"), std::string::npos);
    job.march.cutoff = 0.0f;
    job.march.minDensity = 0.1f;
    EXPECT_NE(message(job).find("no min density"), std::string::npos);
    job.march.minDensity = 0.0f;
    job.march.estimator = Estimator::Adaptive;
    job.march.stepDepth = 0.0f;
    EXPECT_NE(message(job).find("step depth"), std::string::npos);
}

/// Russian roulette on transmittance (integrator.h, Roulette) and on shadow rays
/// (LitStepSelection) keeps the march's expectation: over many keys, the mean radiance and
/// transmittance of rays through the cloud grid, lit by two lights (shadow rays play the
/// first too), match the plain march's within 4 standard errors, for each roulette alone and
/// both, the march estimator (three attenuation variants) and the adaptive one; rays take
/// fewer samples on average.
TEST(Estimators, RouletteKeepsTheMarchsExpectation)
{
    const auto grid = loadGrid(std::string(VDBMARCH_DATA) + "/grids/cloud.vdb");
    const GridField field = makeGridField(*grid, 1.0f, true);
    const GridSampler sampler(field);
    const Light lights[2] = {
        Light{LightType::Directional, normalize(Vec3(0.3f, 1.0f, 0.2f)), Vec3(), Vec3(1.0f), 2.0f},
        Light{LightType::Point, Vec3(), Vec3(0.5f, 1.5f, 0.5f), Vec3(1.0f, 0.8f, 0.6f), 4.0f}};
    SceneView s;
    s.medium.sigmaS = Vec3(8.0f, 9.0f, 10.0f);
    s.medium.sigmaA = Vec3(1.0f);
    s.lights = lights;
    s.lightCount = 2;
    s.march.steps = 64;
    s.march.shadowSteps = 16;
    const Bounds b = field.worldBox;
    const Vec3 centre = (b.lo + b.hi) * 0.5f;
    const Ray rays[2] = {
        Ray{centre - Vec3(0.0f, 0.0f, 3.0f), Vec3(0.0f, 0.0f, 1.0f)},
        Ray{centre + Vec3(-2.0f, 0.3f, -2.0f), normalize(Vec3(1.0f, -0.1f, 1.0f))}};
    for (const Estimator e : {Estimator::March, Estimator::Adaptive})
        for (const Attenuation a :
             {Attenuation::OpticalDepth, Attenuation::Incremental, Attenuation::Powf})
            for (const Ray& ray : rays)
                for (const Vec3 roulettes :
                     {Vec3(0.2f, 0.0f, 0.0f), Vec3(0.0f, 0.2f, 0.0f), Vec3(0.2f, 0.2f, 0.0f)}) {
                    if (e == Estimator::Adaptive && a != Attenuation::OpticalDepth) continue;
                    const std::string what = std::string(estimatorName(e)) + " " +
                                             attenuationName(a) + " roulette " +
                                             std::to_string(roulettes.x) + " shadow roulette " +
                                             std::to_string(roulettes.y);
                    dispatchAttenuation(a, [&](auto tag) {
                        constexpr Attenuation A = decltype(tag)::value;
                        const auto march = [&](const SceneView& view, uint32_t key) {
                            return e == Estimator::Adaptive
                                       ? marchRay<A, Estimator::Adaptive>(sampler, view, ray, key)
                                       : marchRay<A>(sampler, view, ray, key);
                        };
                        const RaySample plain = march(s, 1u);
                        ASSERT_LT(plain.transmittance.x, 0.05f)
                            << what << ": the ray is nearly opaque";
                        SceneView r = s;
                        r.march.roulette = roulettes.x;
                        r.march.shadowRoulette = roulettes.y;
                        const int keys = 4000;
                        std::vector<double> radiance, transmittance;
                        uint64_t samples = 0;
                        for (int k = 0; k < keys; ++k) {
                            const RaySample x = march(r, pixelKey(k, 3, 0, 5u));
                            radiance.push_back(x.radiance.y);
                            transmittance.push_back(x.transmittance.y);
                            samples += x.primarySamples + x.shadowSamples;
                        }
                        const MeanSe l = meanSe(radiance), t = meanSe(transmittance);
                        EXPECT_NEAR(l.mean, plain.radiance.y, 4.0 * l.se + 1e-7) << what;
                        EXPECT_NEAR(t.mean, plain.transmittance.y, 4.0 * t.se + 1e-9) << what;
                        EXPECT_GT(l.se, 0.0) << what << ": the roulette never played";
                        EXPECT_LT(double(samples) / keys,
                                  0.9 * double(plain.primarySamples + plain.shadowSamples))
                            << what;
                    });
                }
}

/// The roulettes draw by step index, never by the samples taken, so skipping empty space
/// (fewer samples, the same steps) leaves an image that plays them unchanged; the roulettes
/// did play (the image is not the plain march's). (Adaptive steps are sized by the majorant
/// cells that skipping walks: without them they are other steps.)
TEST(Estimators, RoulettesLeaveSkippingExact)
{
    const auto grid = loadGrid(std::string(VDBMARCH_DATA) + "/grids/cloud.vdb");
    const auto spec = [&](bool skip) {
        DensitySpec d;
        d.hasGrid = true;
        d.grid = makeGridField(*grid, 1.0f, skip);
        d.gridOwner = grid;
        return d;
    };
    RenderJob job;
    job.width = 64;
    job.height = 36;
    job.camera.position = Vec3(0.0f, 0.3f, 4.2f);
    job.camera.lookAt = Vec3(0.0f);
    job.camera.fovDegrees = 42.0f;
    job.medium.sigmaA = Vec3(0.4f);
    job.medium.sigmaS = Vec3(14.0f, 14.5f, 15.0f);
    job.lights.push_back(Light{LightType::Directional, normalize(Vec3(0.5f, 0.8f, 0.35f)), Vec3(),
                               Vec3(1.0f), 5.0f});
    job.lights.push_back(
        Light{LightType::Point, Vec3(), Vec3(-1.5f, -0.9f, 1.3f), Vec3(1.0f, 0.5f, 0.15f), 3.0f});
    job.march.stepSize = 0.015f;
    job.march.shadowStepSize = 0.03f;
    job.march.roulette = job.march.shadowRoulette = 0.0f;
    Image plain, skipped, marched;
    renderCpu(spec(true), job, plain);
    job.march.roulette = job.march.shadowRoulette = 0.2f;
    const RenderStats on = renderCpu(spec(true), job, skipped);
    const RenderStats off = renderCpu(spec(false), job, marched);
    double maxDiff = 0.0, played = 0.0;
    for (size_t i = 0; i < skipped.rgba.size(); ++i) {
        maxDiff = std::max(maxDiff, double(std::fabs(skipped.rgba[i] - marched.rgba[i])));
        played = std::max(played, double(std::fabs(skipped.rgba[i] - plain.rgba[i])));
    }
    EXPECT_EQ(maxDiff, 0.0);
    EXPECT_GT(played, 1e-3) << "the roulettes never played";
    EXPECT_LT(on.densitySamples, off.densitySamples);
}

/// The roulettes' thresholds are refused outside [0, 1) and with the tracking estimators,
/// which play their own, and the path transport.
TEST(Estimators, RouletteOutOfRangeOrWithTrackingIsRefused)
{
    for (const bool shadow : {false, true}) {
        const auto refused = [shadow](float roulette, Estimator e,
                                      Transport t = Transport::Single) {
            RenderJob job;
            (shadow ? job.march.shadowRoulette : job.march.roulette) = roulette;
            job.march.estimator = e;
            job.march.transport = t;
            try {
                validateJob(job);
            } catch (const std::invalid_argument&) {
                return true;
            }
            return false;
        };
        EXPECT_FALSE(refused(0.0f, Estimator::March));
        EXPECT_FALSE(refused(0.5f, Estimator::March));
        EXPECT_FALSE(refused(0.5f, Estimator::Adaptive));
        EXPECT_TRUE(refused(1.0f, Estimator::March));
        EXPECT_TRUE(refused(-0.1f, Estimator::March));
        EXPECT_TRUE(refused(std::nanf(""), Estimator::March));
        EXPECT_TRUE(refused(0.5f, Estimator::Ratio));
        EXPECT_TRUE(refused(0.5f, Estimator::Delta));
        EXPECT_FALSE(refused(0.0f, Estimator::Ratio));
        EXPECT_TRUE(refused(0.5f, Estimator::March, Transport::Path));
    }
}

}  // namespace
}  // namespace vdbm
