// The single-scattering integrator against closed forms.
#include "density/procedural.h"
#include "march/render.h"
#include "test_util.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <utility>
#include <vector>

namespace vdbm {
namespace {

// Phase function should integrate to 1 over the sphere (midpoint rule in cos theta).
TEST(Phase, HenyeyGreensteinIntegratesToOne)
{
    for (float g : {-0.9f, -0.3f, 0.0f, 0.5f, 0.9f}) {
        const int n = 200000;
        double sum = 0.0;
        for (int i = 0; i < n; ++i) sum += phaseHG(-1.0f + 2.0f * (i + 0.5f) / n, g);
        EXPECT_NEAR(sum * 2.0 / n * 2.0 * M_PI, 1.0, 2e-3) << "g=" << g;
    }
}

/// Homogeneous slab of thickness D seen orthographically along the light direction, light
/// behind the camera, isotropic phase: L = E albedo / (4 pi) * (1 - exp(-2 sigma_t D)) / 2.
TEST(Integrator, SingleScatteringSlabMatchesClosedForm)
{
    for (float sigmaT : {0.1f, 1.0f, 4.0f}) {
        const float D = 0.8f, albedo = 0.7f, E = 3.0f;
        ConstantBox slab{Bounds{Vec3(-50.0f, -50.0f, -D), Vec3(50.0f, 50.0f, 0.0f)}, 1.0f};
        RenderJob job = test::slabJob(sigmaT, albedo, E, 4, 4);
        job.march.steps = 4096;
        job.march.shadowSteps = 64;
        for (Attenuation a : test::kAllVariants) {
            job.march.attenuation = a;
            Image image;
            DensitySpec spec;
            spec.leaves.push_back(FieldLeaf{});
            spec.leaves[0].kind = FieldKind::ConstantBox;
            spec.leaves[0].box = slab;
            renderCpu(spec, job, image, {}, 1);
            const double exact =
                E * albedo / (4.0 * M_PI) * (1.0 - std::exp(-2.0 * sigmaT * D)) / 2.0;
            for (int p = 0; p < job.width * job.height; ++p) {
                EXPECT_NEAR(image.rgba[p * 4] / exact, 1.0, 1e-3)
                    << "sigma_t=" << sigmaT << " variant=" << int(a);
                EXPECT_NEAR(image.rgba[p * 4 + 3], 1.0 - std::exp(-sigmaT * D), 1e-5);
            }
        }
    }
}

/// No light: no radiance, and no shadow samples are taken.
TEST(Integrator, WithoutLightsTakesOnlyPrimarySamples)
{
    ConstantSphere sphere{Vec3(), 1.0f, 2.0f};
    SceneView s = test::transmittanceView(50);
    s.march.shadowSteps = 10;
    const RaySample r =
        marchRay<Attenuation::OpticalDepth>(sphere, s, Ray{Vec3(0, 0, -5), Vec3(0, 0, 1)}, 0u);
    EXPECT_EQ(r.primarySamples, 50u);
    EXPECT_EQ(r.shadowSamples, 0u);
    EXPECT_EQ(r.radiance.x, 0.0f);
    EXPECT_NEAR(r.transmittance.x, std::exp(-4.0f), 1e-6);
}

/// Each lit sample with density casts one shadow ray of M steps per light.
TEST(Integrator, CountsShadowSamplesPerLight)
{
    ConstantBox box{Bounds{Vec3(-1.0f), Vec3(1.0f)}, 1.0f};
    SceneView s = test::transmittanceView(20);
    s.march.shadowSteps = 7;
    const Light lights[2] = {Light{LightType::Directional, Vec3(0, 1, 0), Vec3(), Vec3(1.0f), 1.0f},
                             Light{LightType::Point, Vec3(), Vec3(0, 3, 0), Vec3(1.0f), 1.0f}};
    s.lights = lights;
    s.lightCount = 2;
    const RaySample r =
        marchRay<Attenuation::OpticalDepth>(box, s, Ray{Vec3(0, 0, -5), Vec3(0, 0, 1)}, 0u);
    EXPECT_EQ(r.primarySamples, 20u);
    EXPECT_EQ(r.shadowSamples, 20u * 2u * 7u);
    EXPECT_GT(r.radiance.x, 0.0f);
}

/// A light policy that deals out steps (kDealsSteps, as the CUDA per-step strategy does) on
/// one thread: it holds up to G lit steps and marches their shadow rays when it holds G, and
/// the rest at the ray's end, in order; and it reads the primary ray G samples ahead, from the
/// index it is asked for, as the device's lanes do together. marchRay must hand it every lit
/// step once, with the weight inline uses, and end the ray, and the samples read ahead must be
/// inline's: the radiance is then inline's, bit for bit.
template <int G>
struct HeldSteps : InlineInscatter {
    static constexpr bool kDealsSteps = true;
    Vec3 at[G], weight[G];
    uint32_t key[G] = {};
    int held = 0;
    float ahead[G] = {};
    int base = -G;
    float baseT0 = kInf;
    template <class Along>
    float sample(const Along& along, int i, int n, float t0, float dt, float u)
    {
        if (t0 != baseT0 || i < base || i >= base + G) {
            base = i, baseT0 = t0;
            for (int k = 0; k < G; ++k)
                ahead[k] = i + k < n ? along(t0 + (float(i + k) + u) * dt) : 0.0f;
        }
        return ahead[i - base];
    }
    int* steps = nullptr;    ///< counts the steps handed over
    int* batches = nullptr;  ///< counts the marches of held steps
    template <Attenuation A, Estimator E, class Density>
    void addStep(const Density& d, const SceneView& s, Vec3 x, Vec3 dir, uint32_t k, Vec3 w,
                 Vec3& radiance, uint64_t& samples)
    {
        ++*steps;
        at[held] = x, key[held] = k, weight[held] = w;
        if (++held == G) endRay<A, E>(d, s, dir, radiance, samples);
    }
    template <Attenuation A, Estimator E, class Density>
    void endRay(const Density& d, const SceneView& s, Vec3 dir, Vec3& radiance, uint64_t& samples)
    {
        for (int i = 0; i < held; ++i)
            radiance +=
                weight[i] * InlineInscatter::operator()<A, E>(d, s, at[i], dir, key[i], samples);
        *batches += held > 0;
        held = 0;
    }
};

TEST(Integrator, StepsDealtOutAddUpToInline)
{
    ConstantSphere sphere{Vec3(0.1f, 0.0f, 0.0f), 1.0f, 1.5f};
    const Light lights[2] = {Light{LightType::Directional, Vec3(0, 1, 0), Vec3(), Vec3(1.0f), 1.0f},
                             Light{LightType::Point, Vec3(), Vec3(0, 3, 1), Vec3(1.0f), 2.0f}};
    for (int steps : {1, 3, 7, 8, 9, 100}) {
        for (auto [cutoff, jitter] :
             {std::pair{0.0f, false}, std::pair{0.2f, false}, std::pair{0.0f, true}}) {
            SceneView s = test::transmittanceView(steps);
            s.march.shadowSteps = 5;
            s.march.cutoff = cutoff;
            s.march.jitter = jitter;
            s.lights = lights;
            s.lightCount = 2;
            const Ray ray{Vec3(0, 0.2f, -5), Vec3(0, 0, 1)};
            const RaySample inline_ = marchRay<Attenuation::Incremental>(sphere, s, ray, 9u);
            int handed = 0, batches = 0;
            HeldSteps<8> held;
            held.steps = &handed;
            held.batches = &batches;
            const RaySample dealt = marchRay<Attenuation::Incremental>(sphere, s, ray, 9u, held);
            const std::string what = std::to_string(steps) + " steps, cutoff " +
                                     std::to_string(cutoff) + (jitter ? ", jitter" : "");
            EXPECT_EQ(dealt.radiance.x, inline_.radiance.x) << what;
            EXPECT_EQ(dealt.radiance.z, inline_.radiance.z) << what;
            EXPECT_EQ(dealt.transmittance.x, inline_.transmittance.x) << what;
            EXPECT_EQ(dealt.primarySamples, inline_.primarySamples) << what;
            EXPECT_EQ(dealt.shadowSamples, inline_.shadowSamples) << what;
            EXPECT_GT(inline_.radiance.x, 0.0f) << what;
            // Held steps are marched 8 at a time, the rest at the end. Without the cutoff
            // (which ends shadow rays too) and jitter (which may put a sample on the sphere's
            // rim, where a shadow ray grazes it and takes no steps), each lit step sent 2
            // shadow rays of 5 steps.
            EXPECT_GT(handed, 0) << what;
            EXPECT_EQ(batches, (handed + 7) / 8) << what;
            if (cutoff == 0.0f && !jitter) {
                EXPECT_EQ(uint64_t(handed) * 10u, inline_.shadowSamples) << what;
            }
        }
    }
}

/// The transmittance cutoff stops a ray early (biased, off by default): fewer samples, and a
/// transmittance no larger than the cutoff.
TEST(Integrator, CutoffStopsOpaqueRaysEarly)
{
    ConstantBox box{Bounds{Vec3(-1.0f), Vec3(1.0f)}, 5.0f};
    SceneView s = test::transmittanceView(1000);
    const Ray ray{Vec3(0, 0, -5), Vec3(0, 0, 1)};
    const RaySample full = marchRay<Attenuation::OpticalDepth>(box, s, ray, 0u);
    s.march.cutoff = 0.01f;
    const RaySample cut = marchRay<Attenuation::OpticalDepth>(box, s, ray, 0u);
    EXPECT_EQ(full.primarySamples, 1000u);
    EXPECT_LT(cut.primarySamples, 500u);
    EXPECT_LE(cut.transmittance.x, 0.0101f);
}

/// Jittered positions are still unbiased for a constant field, and differ between seeds.
TEST(Integrator, JitterKeepsHomogeneousTransmittance)
{
    ConstantSphere sphere{Vec3(), 1.0f, 1.0f};
    SceneView s = test::transmittanceView(64);
    s.march.jitter = true;
    const Ray ray{Vec3(0, 0.3f, -5), Vec3(0, 0, 1)};
    const float chord = 2.0f * std::sqrt(1.0f - 0.09f);
    const RaySample a = marchRay<Attenuation::OpticalDepth>(sphere, s, ray, 1u);
    const RaySample b = marchRay<Attenuation::OpticalDepth>(sphere, s, ray, 2u);
    EXPECT_NEAR(a.transmittance.x, std::exp(-chord), 1e-5);
    EXPECT_NEAR(b.transmittance.x, std::exp(-chord), 1e-5);
}

TEST(Render, RejectsAbsurdJobs)
{
    DensitySpec spec;
    spec.leaves.push_back(FieldLeaf{});
    spec.leaves[0].box = ConstantBox{Bounds{Vec3(-1.0f), Vec3(1.0f)}, 1.0f};
    Image image;
    RenderJob job;
    job.width = 0;
    EXPECT_THROW(renderCpu(spec, job, image), std::invalid_argument);
    job = RenderJob{};
    job.march.spp = 0;
    EXPECT_THROW(renderCpu(spec, job, image), std::invalid_argument);
    job = RenderJob{};
    job.medium.g = 1.0f;
    EXPECT_THROW(renderCpu(spec, job, image), std::invalid_argument);
    job = RenderJob{};
    job.camera.lookAt = job.camera.position;
    EXPECT_THROW(renderCpu(spec, job, image), std::invalid_argument);
    job = RenderJob{};
    job.camera.up = job.camera.lookAt - job.camera.position;
    EXPECT_THROW(renderCpu(spec, job, image), std::invalid_argument);
    for (int lanes : {0, 3, 16}) {
        job = RenderJob{};
        job.stepLanes = lanes;
        EXPECT_THROW(renderCpu(spec, job, image), std::invalid_argument) << lanes << " lanes";
    }
    for (const PixelWindow w : {PixelWindow{-1, 0, 4, 4}, PixelWindow{0, 0, 641, 1},
                                PixelWindow{630, 350, 11, 10}, PixelWindow{0, 0, 4, 0}}) {
        job = RenderJob{};
        job.window = w;
        EXPECT_THROW(renderCpu(spec, job, image), std::invalid_argument)
            << w.x << "," << w.y << " " << w.width << "x" << w.height;
    }
}

/// A window of the frame (what an MPI rank renders) holds the pixels a render of the whole
/// frame gives there, bit for bit: single scattering with jittered samples, and paths.
TEST(Render, WindowsAreTheFramesPixels)
{
    const DensitySpec spec = test::constantSphere(Vec3(0.0f), 1.0f);
    RenderJob job;
    job.width = 37;
    job.height = 23;
    job.camera.position = Vec3(0, 0, 4);
    job.medium.sigmaS = Vec3(2.0f);
    job.lights.push_back(Light{});
    job.march.spp = 3;
    job.march.jitter = true;
    for (const Transport transport : {Transport::Single, Transport::Path}) {
        job.march.transport = transport;
        job.march.bounces = transport == Transport::Path ? 4 : 1;
        job.window = PixelWindow{};
        Image whole;
        renderCpu(spec, job, whole);
        for (const PixelWindow w : {PixelWindow{0, 0, 37, 23}, PixelWindow{5, 3, 17, 11},
                                    PixelWindow{36, 22, 1, 1}, PixelWindow{0, 20, 37, 3}}) {
            job.window = w;
            Image part;
            renderCpu(spec, job, part);
            ASSERT_EQ(part.width, w.width);
            ASSERT_EQ(part.height, w.height);
            for (int y = 0; y < w.height; ++y)
                for (int x = 0; x < w.width; ++x)
                    for (int c = 0; c < 4; ++c)
                        ASSERT_EQ(part.rgba[(size_t(y) * w.width + x) * 4 + c],
                                  whole.rgba[(size_t(y + w.y) * job.width + x + w.x) * 4 + c])
                            << transportName(transport) << " window at " << w.x << "," << w.y
                            << ", pixel " << x << "," << y;
        }
    }
}

/// What the CUDA backend runs for each strategy asked for (planShadows, the one place that
/// decides it for renderCuda and the benchmark): the lanes per pixel; auto's arms only where the
/// pixels leave a 132-SM device's 2048 threads per SM idle, per-step for a grid with 1000+
/// primary and 100+ shadow steps, per-light for 4+ lights; per-step's lanes from the
/// job; the fallbacks to inline named.
TEST(Render, ShadowPlanPerStrategy)
{
    const auto job = [](int width, int height, int lights, int steps = 100, int shadow = 10) {
        RenderJob j;
        j.width = width;
        j.height = height;
        j.lights.assign(size_t(lights), Light{});
        j.march.steps = steps;
        j.march.shadowSteps = shadow;
        return j;
    };
    DensitySpec procedural;
    procedural.leaves.push_back(FieldLeaf{});
    DensitySpec grid;
    grid.hasGrid = true;
    const auto plan = [](const RenderJob& j, ShadowStrategy asked, const DensitySpec& d) {
        const ShadowPlan p = planShadows(d, j, asked, 132);
        return std::string(strategyName(p.strategy)) + " " + std::to_string(p.lanes) +
               (p.fallback ? std::string(" (") + p.fallback + ")" : std::string());
    };
    using S = ShadowStrategy;
    for (const DensitySpec* d : {&procedural, &grid}) {
        const std::string what = d->hasGrid ? "grid" : "procedural";
        EXPECT_EQ(plan(job(480, 270, 1), S::Inline, *d), "inline 1") << what;
        EXPECT_EQ(plan(job(480, 270, 4, 1000, 100), S::Inline, *d), "inline 1") << what;
        for (const auto& [lights, lanes] : std::vector<std::pair<int, int>>{
                 {0, 1}, {1, 1}, {2, 2}, {3, 4}, {4, 4}, {5, 8}, {8, 8}, {9, 32}, {32, 32}})
            EXPECT_EQ(plan(job(1920, 1080, lights), S::PerLight, *d),
                      "per-light " + std::to_string(lanes))
                << what << ", " << lights << " lights";
        // Auto: 480x270 is 129600 pixels, under 132 x 2048 = 270336; 1920x1080 is over.
        EXPECT_EQ(plan(job(480, 270, 4), S::Auto, *d), "per-light 4") << what;
        EXPECT_EQ(plan(job(480, 270, 32), S::Auto, *d), "per-light 32") << what;
        EXPECT_EQ(plan(job(480, 270, 3), S::Auto, *d), "inline 1") << what;
        EXPECT_EQ(plan(job(1920, 1080, 4), S::Auto, *d), "inline 1") << what;
        EXPECT_EQ(plan(job(528, 512, 4), S::Auto, *d), "per-light 4") << what;  // at the edge
        EXPECT_EQ(plan(job(529, 512, 4), S::Auto, *d), "inline 1") << what;
        RenderJob steps = job(480, 270, 1);
        EXPECT_EQ(plan(steps, S::PerStep, *d), "per-step 8") << what;
        steps.stepLanes = 4;
        EXPECT_EQ(plan(steps, S::PerStep, *d), "per-step 4") << what;
        EXPECT_EQ(plan(job(480, 270, 0), S::PerStep, *d), "inline 1") << what;  // no shadow rays
        RenderJob adaptive = job(480, 270, 4, 1000, 100);
        adaptive.march.estimator = Estimator::Adaptive;
        EXPECT_EQ(plan(adaptive, S::PerStep, *d),
                  "inline 1 (per-step is built for the march estimator only)")
            << what;
        EXPECT_EQ(plan(adaptive, S::PerLight, *d),
                  "inline 1 (per-light is built for the march estimator only)")
            << what;
        EXPECT_EQ(plan(adaptive, S::Auto, *d), "inline 1") << what;
    }
    // Auto's per-step arm: the grid only, small frames, 1000+ primary and 100+ shadow steps
    // given as counts, before per-light.
    EXPECT_EQ(plan(job(480, 270, 1, 1000, 100), S::Auto, grid), "per-step 8");
    EXPECT_EQ(plan(job(480, 360, 1, 10000, 100), S::Auto, grid), "per-step 8");
    EXPECT_EQ(plan(job(480, 270, 4, 1000, 100), S::Auto, grid), "per-step 8");
    EXPECT_EQ(plan(job(480, 270, 32, 1000, 100), S::Auto, grid), "per-step 8");
    RenderJob four = job(480, 270, 1, 1000, 100);
    four.stepLanes = 4;
    EXPECT_EQ(plan(four, S::Auto, grid), "per-step 4");
    EXPECT_EQ(plan(job(480, 270, 1, 1000, 100), S::Auto, procedural), "inline 1");
    EXPECT_EQ(plan(job(480, 270, 4, 1000, 100), S::Auto, procedural), "per-light 4");
    EXPECT_EQ(plan(job(480, 270, 1, 999, 100), S::Auto, grid), "inline 1");
    EXPECT_EQ(plan(job(480, 270, 1, 10000, 99), S::Auto, grid), "inline 1");
    EXPECT_EQ(plan(job(480, 360, 1, 10000, 10), S::Auto, grid), "inline 1");  // the seed case
    EXPECT_EQ(plan(job(1920, 1080, 1, 1000, 100), S::Auto, grid), "inline 1");
    EXPECT_EQ(plan(job(480, 270, 0, 1000, 100), S::Auto, grid), "inline 1");
    RenderJob sized = job(480, 270, 1, 1000, 100);
    sized.march.stepSize = 0.01f;  // a step length: the count is the ray's, not known here
    EXPECT_EQ(plan(sized, S::Auto, grid), "inline 1");
}

/// The CUDA backend's step from its pinned stage into an Image: every value lands where it
/// belongs, for counts below, at and across the 2^16-float pieces the copy is split into.
TEST(Render, CopyWithAllCoresCopiesEveryValue)
{
    for (size_t count :
         {size_t(0), size_t(1), size_t(65535), size_t(65536), size_t(65536 * 3 + 7)}) {
        std::vector<float> src(count), dst(count + 1, -1.0f);
        for (size_t i = 0; i < count; ++i) src[i] = float(i) * 0.5f + 1.0f;
        copyWithAllCores(dst.data(), src.data(), count);
        for (size_t i = 0; i < count; ++i)
            ASSERT_EQ(dst[i], src[i]) << "value " << i << " of " << count;
        EXPECT_EQ(dst[count], -1.0f) << "written past the end, count " << count;
    }
}

}  // namespace
}  // namespace vdbm
