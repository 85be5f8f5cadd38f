// Multiple scattering. The path transport (march/path.h): the phase function's sampling,
// furnaces whose radiance is known exactly at any density and albedo, its one-bounce estimate
// against single scattering, and the extremes. The octaves' approximation: its closed form.
#include "cli/scene.h"
#include "march/passes.h"
#include "march/render.h"
#include "march/transport_plan.h"
#include "test_util.h"
#include "volume/volume.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace vdbm {
namespace {

using test::channelMean;
using test::ChannelMean;
using test::noiseCloud;

DensitySpec cloudGrid()
{
    static const auto grid = loadGrid(std::string(VDBMARCH_DATA) + "/grids/cloud.vdb");
    DensitySpec spec;
    spec.hasGrid = true;
    spec.grid = makeGridField(*grid, 1.0f, true);
    spec.gridOwner = grid;
    return spec;
}

RenderJob cloudJob(int width, int height)
{
    RenderJob job;
    job.width = width;
    job.height = height;
    job.camera.position = Vec3(0.0f, 0.3f, 4.0f);
    job.camera.lookAt = Vec3(0.0f);
    job.medium.sigmaA = Vec3(0.0f);
    job.medium.sigmaS = Vec3(8.0f);
    job.march.transport = Transport::Path;
    job.march.bounces = 1000000;
    return job;
}

/// The cosine of HG-sampled directions: its mean is g, and its histogram follows the phase
/// function's distribution P(mu) = (1 - g^2) / (2g) (1 / sqrt(1 + g^2 - 2 g mu) - 1 / (1 + g)).
TEST(Path, HenyeyGreensteinSamplingFollowsThePhaseFunction)
{
    const int n = 200000, bins = 20;
    for (float g : {-0.95f, -0.3f, 0.0f, 0.0005f, 0.5f, 0.99f}) {
        const auto cdf = [&](double mu) {
            if (std::fabs(g) < 1e-3f) return (mu + 1.0) / 2.0;
            return (1.0 - double(g) * g) / (2.0 * g) *
                   (1.0 / std::sqrt(1.0 + double(g) * g - 2.0 * g * mu) - 1.0 / (1.0 + g));
        };
        std::vector<int> count(bins, 0);
        HashStream rng{hashCombine(17u, uint32_t(g * 1000.0f + 5000.0f))};
        const Vec3 d = normalize(Vec3(0.3f, -0.5f, 0.8f));
        double sum = 0.0;
        for (int i = 0; i < n; ++i) {
            const float u0 = rng.next(), u1 = rng.next();
            const Vec3 w = sampleHG(d, g, u0, u1);
            ASSERT_NEAR(length(w), 1.0f, 1e-5f);
            const double mu = dot(w, d);
            sum += mu;
            ++count[std::min(bins - 1, int((mu + 1.0) / 2.0 * bins))];
        }
        EXPECT_NEAR(sum / n, g, 4.0 * std::sqrt(1.0 / 3.0 / n) + 1e-3) << "g " << g;
        for (int b = 0; b < bins; ++b) {
            const double p = cdf(-1.0 + 2.0 * (b + 1) / bins) - cdf(-1.0 + 2.0 * b / bins);
            const double expected = p * n, sigma = std::sqrt(expected * (1.0 - p)) + 1.0;
            EXPECT_NEAR(count[b], expected, 5.0 * sigma) << "g " << g << " bin " << b;
        }
    }
}

/// The white furnace: a medium that absorbs nothing, inside an environment of radiance 1, with
/// unlimited bounces, sends radiance 1 toward the camera everywhere, whatever its density and
/// phase function: every path ends by leaving the medium, with weight 1. A grey medium keeps
/// the weight at exactly 1, so each pixel is 1 to rounding; a chromatic one (spectral
/// tracking) within its noise.
TEST(Path, WhiteFurnaceIsOneEverywhere)
{
    struct Case {
        const char* name;
        DensitySpec spec;
        float g;
    };
    DensitySpec box;
    box.leaves.push_back(FieldLeaf{});
    box.leaves[0].kind = FieldKind::ConstantBox;
    box.leaves[0].box = ConstantBox{Bounds{Vec3(-1.0f), Vec3(1.0f)}, 1.0f};
    const Case cases[] = {{"noise cloud", noiseCloud(), 0.0f},
                          {"noise cloud, g 0.9", noiseCloud(), 0.9f},
                          {"box, g -0.7", box, -0.7f},
                          {"cloud grid", cloudGrid(), 0.4f}};
    for (const Case& c : cases) {
        RenderJob job = cloudJob(24, 16);
        job.medium.g = c.g;
        job.environment = constantEnvironment(Vec3(1.0f));
        Image image;
        renderCpu(c.spec, job, image);
        double alpha = 0.0;
        for (size_t p = 0; p < image.rgba.size() / 4; ++p) {
            for (int ch = 0; ch < 3; ++ch)
                ASSERT_NEAR(image.rgba[p * 4 + ch], 1.0f, 1e-5f) << c.name << " pixel " << p;
            alpha += image.rgba[p * 4 + 3];
        }
        EXPECT_GT(alpha, 1.0) << c.name << ": the rays met no medium";
        // Chromatic: each channel's mean is 1 within its noise.
        job.medium.sigmaS = Vec3(3.0f, 8.0f, 20.0f);
        job.march.spp = 4;
        renderCpu(c.spec, job, image);
        for (int ch = 0; ch < 3; ++ch) {
            const ChannelMean m = channelMean(image, ch);
            EXPECT_NEAR(m.mean, 1.0, 4.0 * m.stderr_ + 1e-6) << c.name << " channel " << ch;
        }
    }
}

/// What a path carries never grows past what Russian roulette allows. Spectral tracking keeps
/// the sum of the weight's channels (3 at the camera) through null and real collisions, and
/// roulette, playing where the largest channel is below 1, divides by that channel: so no
/// path's weight sums to more than 3. In a furnace of radiance 1 without absorption, one path a
/// pixel, each pixel is the weight its path escaped with: R + G + B <= 3, for chromatic media
/// whose channels' weights part far, and for a majorant that bounds the density loosely.
TEST(Path, WeightsStayWithinWhatRouletteAllows)
{
    DensitySpec box;
    box.leaves.push_back(FieldLeaf{});
    box.leaves[0].kind = FieldKind::ConstantBox;
    box.leaves[0].box = ConstantBox{Bounds{Vec3(-1.0f), Vec3(1.0f)}, 1.0f};
    for (const DensitySpec& spec : {noiseCloud(), box, cloudGrid()})
        for (const Vec3 sigmaS : {Vec3(1.0f, 4.0f, 16.0f), Vec3(30.0f, 2.0f, 0.5f)}) {
            RenderJob job = cloudJob(40, 24);
            job.medium.sigmaS = sigmaS;
            job.medium.g = 0.6f;
            job.environment = constantEnvironment(Vec3(1.0f));
            Image image;
            renderCpu(spec, job, image);
            double most = 0.0, parted = 0.0;
            for (size_t p = 0; p < image.rgba.size(); p += 4) {
                const float* v = &image.rgba[p];
                ASSERT_TRUE(v[0] >= 0.0f && v[1] >= 0.0f && v[2] >= 0.0f) << p;
                most = std::max(most, double(v[0]) + v[1] + v[2]);
                parted = std::max(
                    parted, double(std::max({v[0], v[1], v[2]}) - std::min({v[0], v[1], v[2]})));
            }
            EXPECT_LE(most, 3.0 + 1e-4);
            EXPECT_GT(parted, 0.5) << "the channels' weights part";
        }
}

/// The furnace with emission: a medium emitting L_e inside an environment of radiance L_e
/// sends L_e everywhere, whatever its albedo (L = L_e solves the transport equation: the
/// emitted sigma_a L_e and the in-scattered sigma_s L_e replace the extinguished sigma_t L_e).
TEST(Path, EmittingFurnaceIsItsEmission)
{
    const Vec3 Le(0.5f, 1.0f, 2.0f);
    for (float albedo : {0.0f, 0.5f, 0.95f}) {
        RenderJob job = cloudJob(24, 16);
        job.medium.sigmaA = Vec3((1.0f - albedo) * 8.0f);
        job.medium.sigmaS = Vec3(albedo * 8.0f);
        job.medium.emission = Le;
        job.environment = constantEnvironment(Le);
        job.march.spp = 4;
        Image image;
        renderCpu(noiseCloud(), job, image);
        for (int ch = 0; ch < 3; ++ch) {
            const ChannelMean m = channelMean(image, ch);
            EXPECT_NEAR(m.mean, Le[ch], 4.0 * m.stderr_ + 1e-6) << "albedo " << albedo;
            if (albedo > 0.0f && albedo < 0.9f) {
                EXPECT_GT(m.stderr_, 0.0);
            }
        }
    }
}

/// One bounce of the path tracer estimates single scattering: its mean is the march's (at
/// many steps) within its noise, on grey and chromatic media, and its error falls as 1/sqrt(spp).
TEST(Path, OneBounceIsSingleScattering)
{
    for (const Vec3 sigmaS : {Vec3(6.0f), Vec3(3.0f, 6.0f, 12.0f)}) {
        RenderJob job = cloudJob(32, 24);
        job.medium.sigmaA = Vec3(0.5f);
        job.medium.sigmaS = sigmaS;
        job.medium.g = 0.3f;
        job.lights.push_back(Light{LightType::Directional, normalize(Vec3(0.4f, 0.9f, 0.2f)),
                                   Vec3(), Vec3(1.0f), 3.0f});
        job.lights.push_back(
            Light{LightType::Point, Vec3(), Vec3(-1.5f, 0.5f, 1.5f), Vec3(1.0f, 0.6f, 0.3f), 4.0f});
        RenderJob single = job;
        single.march.transport = Transport::Single;
        single.march.bounces = 1;
        single.march.steps = 400;
        single.march.shadowSteps = 100;
        Image reference;
        renderCpu(noiseCloud(), single, reference);
        job.march.bounces = 1;
        double rmse[2] = {0, 0};
        const int spps[2] = {4, 64};
        for (int k = 0; k < 2; ++k) {
            job.march.spp = spps[k];
            Image image;
            renderCpu(noiseCloud(), job, image);
            for (int ch = 0; ch < 4; ++ch) {
                const ChannelMean d = channelMean(image, ch, &reference);
                EXPECT_NEAR(d.mean, 0.0, 4.0 * d.stderr_ + 2e-4)
                    << "spp " << spps[k] << " channel " << ch << " sigma_s.z " << sigmaS.z;
            }
            double sum = 0.0;
            for (size_t i = 0; i < image.rgba.size(); ++i)
                sum += std::pow(double(image.rgba[i]) - reference.rgba[i], 2.0);
            rmse[k] = std::sqrt(sum / double(image.rgba.size()));
        }
        // 16x the samples: a quarter of the error (the reference's own bias is far below).
        EXPECT_GT(rmse[0] / rmse[1], 3.0) << rmse[0] << " " << rmse[1];
        EXPECT_LT(rmse[0] / rmse[1], 5.3) << rmse[0] << " " << rmse[1];
    }
}

/// One bounce of the path tracer against ratio-tracked single scattering (both unbiased) on the
/// bundled scenes as their files say, lights, media and emission included: each pixel's
/// difference has mean 0 within its noise, in every channel.
TEST(Path, OneBounceMatchesSingleScatteringOnTheBundledScenes)
{
    for (const char* name : {"cloud_grid.json", "cutout.json", "fog.json", "fire_grid.json"}) {
        const Scene scene = loadScene(std::string(VDBMARCH_DATA) + "/scenes/" + name);
        RenderJob single = scene.job;
        single.width = 40;
        single.height = 24;
        single.march.estimator = Estimator::Ratio;
        single.march.roulette = single.march.shadowRoulette = 0.0f;  // ratio plays its own
        single.march.spp = 64;
        RenderJob path = single;
        path.march.estimator = Estimator::March;
        path.march.transport = Transport::Path;
        path.march.bounces = 1;
        Image a, b;
        renderCpu(scene.density, single, a);
        renderCpu(scene.density, path, b);
        double signal = 0.0;
        for (int ch = 0; ch < 4; ++ch) {
            const ChannelMean d = channelMean(b, ch, &a);
            signal += channelMean(a, ch).mean;
            EXPECT_NEAR(d.mean, 0.0, 4.0 * d.stderr_ + 1e-5) << name << " channel " << ch;
        }
        EXPECT_GT(signal, 0.01) << name << ": an image to compare";
    }
}

/// More bounces add light, never remove it: with the same seed a path of more bounces takes
/// the same first events, so every pixel gains. A medium that scatters nothing (albedo 0) is
/// not changed by them.
TEST(Path, BouncesAddLight)
{
    RenderJob job = cloudJob(24, 16);
    job.medium.sigmaA = Vec3(0.3f);
    job.medium.sigmaS = Vec3(9.0f);
    job.lights.push_back(
        Light{LightType::Directional, normalize(Vec3(0.4f, 0.9f, 0.2f)), Vec3(), Vec3(1.0f), 3.0f});
    job.march.spp = 16;
    Image last;
    for (int bounces : {1, 2, 4, 32}) {
        job.march.bounces = bounces;
        Image image;
        renderCpu(noiseCloud(), job, image);
        if (!last.rgba.empty()) {
            for (size_t i = 0; i < image.rgba.size(); ++i)
                if (i % 4 != 3) {
                    ASSERT_GE(image.rgba[i], last.rgba[i]) << bounces << " bounces";
                }
            EXPECT_GT(channelMean(image, 1).mean, channelMean(last, 1).mean * 1.01);
        }
        last = image;
    }
    job.medium.sigmaA = Vec3(9.3f);
    job.medium.sigmaS = Vec3(0.0f);
    Image one, many;
    job.march.bounces = 1;
    renderCpu(noiseCloud(), job, one);
    job.march.bounces = 32;
    renderCpu(noiseCloud(), job, many);
    EXPECT_EQ(one.rgba, many.rgba);
}

/// Absurd but valid media: huge and tiny extinction, albedo 0 and 1, g near +-1, lights inside
/// the medium, empty regions, chromatic scattering: every pixel finite, radiance >= 0, alpha in
/// [0, 1].
TEST(Path, NoNanOrInfAtTheExtremes)
{
    struct Case {
        float sigma, albedo, g;
        Vec3 light;
    };
    const Case cases[] = {{1e4f, 0.5f, 0.0f, Vec3(0.0f, 3.0f, 0.0f)},
                          {1e-6f, 1.0f, 0.0f, Vec3(0.0f, 3.0f, 0.0f)},
                          {20.0f, 1.0f, 0.999f, Vec3(0.0f, 3.0f, 0.0f)},
                          {20.0f, 0.0f, -0.999f, Vec3(0.0f, 0.0f, 0.0f)},
                          {20.0f, 0.9f, -0.999f, Vec3(0.3f, 0.0f, 0.0f)}};
    for (const Case& c : cases) {
        RenderJob job = cloudJob(24, 16);
        job.medium.sigmaA = Vec3((1.0f - c.albedo) * c.sigma);
        job.medium.sigmaS = Vec3(c.albedo * c.sigma, c.albedo * c.sigma * 0.5f, c.albedo * c.sigma);
        job.medium.g = c.g;
        job.march.bounces = 64;
        job.environment = constantEnvironment(Vec3(0.2f));
        Light l;
        l.type = LightType::Point;
        l.position = c.light;
        l.intensity = 10.0f;
        job.lights.push_back(l);
        Image image;
        renderCpu(noiseCloud(), job, image);
        // Spectral tracking's null collisions keep the sum of the weight's channels (a
        // chromatic escape weight may pass 1 in one channel, never on average): alpha is >= 0
        // up to rounding.
        for (size_t i = 0; i < image.rgba.size(); ++i) {
            ASSERT_TRUE(std::isfinite(image.rgba[i])) << "sigma " << c.sigma << " value " << i;
            ASSERT_GE(image.rgba[i], i % 4 == 3 ? -1e-5f : 0.0f)
                << "sigma " << c.sigma << " value " << i;
            if (i % 4 == 3) {
                ASSERT_LE(image.rgba[i], 1.0f);
            }
        }
    }
}

/// The octaves' transport: with a = c = 1 every octave is the single-scattering term, scaled
/// by b^k, so K octaves are (1 - b^K) / (1 - b) times single scattering in every pixel; with
/// a < 1 the shadows thin and the image gains where shadows fell.
TEST(Octaves, ScaleSingleScatteringAsTheirClosedFormSays)
{
    RenderJob job = cloudJob(32, 24);
    job.march.transport = Transport::Single;
    job.march.bounces = 1;
    job.march.steps = 64;
    job.march.shadowSteps = 16;
    job.medium.sigmaA = Vec3(0.5f);
    job.medium.sigmaS = Vec3(6.0f, 7.0f, 8.0f);
    job.medium.g = 0.6f;
    job.lights.push_back(
        Light{LightType::Directional, normalize(Vec3(0.4f, 0.9f, 0.2f)), Vec3(), Vec3(1.0f), 3.0f});
    job.lights.push_back(
        Light{LightType::Point, Vec3(), Vec3(-1.5f, 0.5f, 1.5f), Vec3(1.0f, 0.6f, 0.3f), 4.0f});
    Image single, octaves, thin;
    renderCpu(noiseCloud(), job, single);
    job.march.transport = Transport::Octaves;
    job.march.octaves = Octaves{3, 1.0f, 0.5f, 1.0f};
    renderCpu(noiseCloud(), job, octaves);
    double lit = 0.0;
    for (size_t i = 0; i < single.rgba.size(); ++i) {
        const float expected = i % 4 == 3 ? single.rgba[i] : 1.75f * single.rgba[i];
        ASSERT_NEAR(octaves.rgba[i], expected, 1e-5f * std::max(1.0f, expected)) << "value " << i;
        lit += single.rgba[i];
    }
    ASSERT_GT(lit, 1.0);
    job.march.octaves.a = 0.25f;
    renderCpu(noiseCloud(), job, thin);
    double gained = 0.0;
    for (size_t i = 0; i < thin.rgba.size(); ++i) {
        ASSERT_GE(thin.rgba[i], octaves.rgba[i] * (1.0f - 1e-5f)) << "value " << i;
        gained += thin.rgba[i] - octaves.rgba[i];
    }
    EXPECT_GT(gained, 0.01 * lit);
    job.march.estimator = Estimator::Ratio;
    EXPECT_THROW(validateJob(job), std::invalid_argument);  // no marched transmittance
    job.march.estimator = Estimator::March;
    job.march.octaves.count = 1;
    EXPECT_THROW(validateJob(job), std::invalid_argument);
}

/// `--transport auto`: a thin fog gets single scattering, a moderately thick haze the octaves,
/// a dense cloud of albedo 0.97 the path tracer with bounces enough for 1e-3 of its light.
TEST(TransportPlan, FollowsOpticalDepthAndAlbedo)
{
    RenderJob job = cloudJob(64, 36);
    job.march.transport = Transport::Single;
    job.march.bounces = 1;
    struct Case {
        float sigmaT, albedo;
        Transport expected;
    };
    for (const Case c :
         {Case{0.05f, 0.9f, Transport::Single}, Case{30.0f, 0.05f, Transport::Single},
          Case{0.8f, 0.9f, Transport::Octaves}, Case{30.0f, 0.97f, Transport::Path}}) {
        job.medium.sigmaS = Vec3(c.sigmaT * c.albedo);
        job.medium.sigmaA = Vec3(c.sigmaT * (1.0f - c.albedo));
        const TransportPlan plan = planTransport(noiseCloud(), job);
        EXPECT_EQ(plan.transport, c.expected) << plan.why;
        EXPECT_NEAR(plan.albedo, c.albedo, 1e-6);
        EXPECT_GT(plan.depth, 0.0);
        if (c.expected == Transport::Path) {
            EXPECT_EQ(plan.bounces, 227) << plan.why;  // 0.97^227 < 1e-3 < 0.97^226
        }
        EXPECT_FALSE(plan.why.empty());
    }
}

/// A progressive render's passes add up to one render of all their samples (to rounding);
/// its noise estimate halves with four times the passes; a time limit stops it early.
TEST(Passes, AddUpToOneRenderOfTheirSamples)
{
    RenderJob job = cloudJob(24, 16);
    job.medium.sigmaA = Vec3(0.5f);
    job.march.bounces = 8;
    job.environment = constantEnvironment(Vec3(0.3f));
    job.lights.push_back(
        Light{LightType::Directional, normalize(Vec3(0.4f, 0.9f, 0.2f)), Vec3(), Vec3(1.0f), 3.0f});
    job.march.spp = 16;
    const DensitySpec spec = noiseCloud();
    Image once, passes;
    renderCpu(spec, job, once);
    std::vector<double> noise;
    int taken = 0;
    const RenderStats st = renderInPasses(
        job, passes, 0.0,
        [&](const RenderJob& j, Image& image) { return renderCpu(spec, j, image); },
        [&](int done, int total, double rse) {
            EXPECT_EQ(total, 16);
            EXPECT_EQ(done, int(noise.size()) + 1);
            noise.push_back(rse);
        },
        taken);
    EXPECT_EQ(taken, 16);
    EXPECT_GT(st.densitySamples, 0u);
    ASSERT_EQ(passes.rgba.size(), once.rgba.size());
    for (size_t i = 0; i < once.rgba.size(); ++i)
        ASSERT_NEAR(passes.rgba[i], once.rgba[i], 1e-5f * std::max(1.0f, once.rgba[i])) << i;
    ASSERT_EQ(noise.size(), 16u);
    EXPECT_EQ(noise[0], 0.0);
    EXPECT_GT(noise[3], 0.0);
    EXPECT_NEAR(noise[15] / noise[3], 0.5, 0.15);  // 1 / sqrt(4)
    const RenderStats quick = renderInPasses(
        job, passes, 1e-9,
        [&](const RenderJob& j, Image& image) { return renderCpu(spec, j, image); }, {}, taken);
    EXPECT_EQ(taken, 1);
    EXPECT_LT(quick.densitySamples, st.densitySamples);
}

/// The path transport's settings are checked before any work.
TEST(Path, SettingsAreChecked)
{
    RenderJob job = cloudJob(8, 8);
    job.march.bounces = 0;
    EXPECT_THROW(validateJob(job), std::invalid_argument);
    job.march.bounces = 4;
    job.march.cutoff = 0.01f;
    EXPECT_THROW(validateJob(job), std::invalid_argument);
    job.march.cutoff = 0.0f;
    job.march.estimator = Estimator::Ratio;
    EXPECT_THROW(validateJob(job), std::invalid_argument);
    job.march.estimator = Estimator::March;
    EXPECT_NO_THROW(validateJob(job));
    job.march.transport = Transport::Single;
    EXPECT_THROW(validateJob(job), std::invalid_argument);  // 4 bounces
    job.march.bounces = 1;
    job.environment = constantEnvironment(Vec3(1.0f));
    EXPECT_NO_THROW(validateJob(job));  // single scattering gathers the environment too
    job.environment.samples = 0;
    EXPECT_NO_THROW(validateJob(job));  // seen behind the medium only
    job.environment.samples = -1;
    EXPECT_THROW(validateJob(job), std::invalid_argument);  // directions per lit sample
    job.environment = constantEnvironment(Vec3(1.0f, -1.0f, 1.0f));
    EXPECT_THROW(validateJob(job), std::invalid_argument);
    const ShadowPlan plan =
        planShadows(DensitySpec{}, cloudJob(8, 8), ShadowStrategy::PerLight, 132);
    EXPECT_EQ(plan.strategy, ShadowStrategy::Inline);
    EXPECT_STREQ(plan.fallback, "per-light is built for single scattering");
}

}  // namespace
}  // namespace vdbm
