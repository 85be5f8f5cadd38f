// GPU tests: closed forms on the device and CPU/GPU parity. Without a CUDA device every test
// skips, saying why.
#include "gpu_harness.h"
#include "march/frame_stage.h"
#include "march/render.h"
#include "mesh/mesh.h"
#include "test_util.h"
#include "volume/volume.h"

#include <cuda_runtime.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <string>
#include <thread>
#include <utility>

namespace vdbm {
namespace {

std::string dataDir()
{
    if (const char* env = std::getenv("VDBMARCH_DATA")) return env;
    if (std::filesystem::exists(VDBMARCH_DATA)) return VDBMARCH_DATA;
    return "data";  // the GPU machine runs from the repository root
}

#define REQUIRE_CUDA()                                  \
    do {                                                \
        const CudaDevice dev = probeCuda();             \
        if (!dev.available) GTEST_SKIP() << dev.reason; \
    } while (0)

TEST(Gpu, DeviceIsReported)
{
    const CudaDevice dev = probeCuda();
    if (!dev.available) GTEST_SKIP() << dev.reason;
    std::printf("CUDA device: %s, %d SMs\n", dev.name.c_str(), dev.multiprocessors);
    EXPECT_FALSE(dev.name.empty());
}

/// Homogeneous sphere on the device: T = exp(-sigma_t * chord) within 1e-5 relative at 1024
/// steps, optical depth 1e-6..80, every variant.
TEST(Gpu, HomogeneousSphereMatchesChordForEveryVariant)
{
    REQUIRE_CUDA();
    std::mt19937 rng(21);
    std::uniform_real_distribution<float> uni(0.0f, 1.0f);
    for (double tau : {1e-6, 1e-3, 1.0, 10.0, 40.0, 80.0}) {
        FieldLeaf leaf;
        leaf.kind = FieldKind::ConstantSphere;
        leaf.sphere = ConstantSphere{Vec3(0.2f, -0.1f, 0.3f), 1.2f, float(tau / 2.0)};
        std::vector<Ray> rays;
        std::vector<long double> chords;
        for (int k = 0; k < 256; ++k) {
            const Vec3 dir = test::randomUnit(rng);
            const Vec3 side = normalize(cross(dir, test::randomUnit(rng)));
            const Vec3 closest =
                leaf.sphere.center + side * (0.95f * leaf.sphere.radius * uni(rng));
            const Ray ray{closest - dir * 6.0f, dir};
            long double b = 0, c = 0, a2 = 0;
            for (int i = 0; i < 3; ++i) {
                const long double oc = (long double)ray.origin[i] - leaf.sphere.center[i];
                a2 += (long double)ray.dir[i] * ray.dir[i];
                b += oc * ray.dir[i];
                c += oc * oc;
            }
            c -= (long double)leaf.sphere.radius * leaf.sphere.radius;
            rays.push_back(ray);
            chords.push_back(2.0L * std::sqrt(b * b - a2 * c) / a2);
        }
        for (Attenuation a : test::kAllVariants) {
            const auto t = test::deviceTransmittance(leaf, test::transmittanceView(1024), rays, a);
            double worst = 0.0;
            for (size_t i = 0; i < rays.size(); ++i) {
                // Rays past float underflow (optical depth > 87) are the next test's business.
                if ((long double)leaf.sphere.density * chords[i] > 85.0L) continue;
                const long double exact = std::exp(-(long double)leaf.sphere.density * chords[i]);
                worst = std::max(worst, double(std::fabs((long double)t[i] - exact) / exact));
            }
            EXPECT_LT(worst, 1e-5) << "variant " << int(a) << " tau " << tau;
        }
    }
}

/// Extremes on the device: T in [0, 1], never NaN, exactly 0 past float underflow.
TEST(Gpu, TransmittanceStaysBoundedAndUnderflowsToZero)
{
    REQUIRE_CUDA();
    const Ray ray{Vec3(0.1f, 0.2f, -5.0f), Vec3(0, 0, 1)};
    for (Attenuation a : test::kAllVariants)
        for (int steps : {1, 10, 1024})
            for (double tau : {0.0, 1.0, 50.0, 88.0, 200.0, 1e4}) {
                FieldLeaf leaf;
                leaf.box = ConstantBox{Bounds{Vec3(-1.0f), Vec3(1.0f)}, float(tau / 2.0)};
                const float t =
                    test::deviceTransmittance(leaf, test::transmittanceView(steps), {ray}, a)[0];
                ASSERT_FALSE(std::isnan(t));
                ASSERT_GE(t, 0.0f);
                ASSERT_LE(t, 1.0f);
                if (tau >= 88.0) {
                    EXPECT_EQ(t, 0.0f) << "variant " << int(a) << " steps " << steps;
                }
                if (tau <= 50.0) {
                    EXPECT_NEAR(t / std::exp(-tau), 1.0, 1e-4) << "variant " << int(a);
                }
            }
}

/// Constant density over a million steps on the device (tests/test_transmittance.cpp's drift
/// test, through a box): every variant within 1e-5 of exp(-tau) and within 2e-6 of the CPU's
/// march of the same ray.
TEST(Gpu, ConstantDensityDoesNotDriftOverMillionsOfSteps)
{
    REQUIRE_CUDA();
    const Ray ray{Vec3(0.1f, 0.2f, -5.0f), Vec3(0, 0, 1)};
    for (Attenuation a : test::kAllVariants)
        for (int steps : {1000, 1000000})
            for (double tau : {0.03, 1.0, 10.0}) {
                FieldLeaf leaf;
                leaf.box = ConstantBox{Bounds{Vec3(-1.0f), Vec3(1.0f)}, float(tau / 2.0)};
                const SceneView view = test::transmittanceView(steps);
                const float gpu = test::deviceTransmittance(leaf, view, {ray}, a)[0];
                const float cpu = test::transmittance(leaf.box, view, ray, a).x;
                const std::string what = std::string(attenuationName(a)) + " steps " +
                                         std::to_string(steps) + " tau " + std::to_string(tau);
                EXPECT_NEAR(gpu / std::exp(-tau), 1.0, 1e-5) << what;
                EXPECT_NEAR(gpu / cpu, 1.0, 2e-6) << what;
            }
}

/// The extremes of tests/test_extremes.cpp on the device (issue 6 asks for both backends): a
/// million steps, sigma_t * dt of 50 and of 2e4 in one step, a sphere 1e6 units from the
/// origin, rays grazing a box's face, edge and corners or tangent to a sphere, a zero-length
/// segment. On the device T is finite and in [0, 1], exactly 0 or 1 where the CPU's is, and
/// otherwise within issue 4's parity tolerance (1e-4 relative) of the CPU's, which
/// test_extremes.cpp holds to the closed forms.
TEST(Gpu, ExtremesAgreeWithTheCpu)
{
    REQUIRE_CUDA();
    auto sphere = [](Vec3 c, float r, float density) {
        FieldLeaf l;
        l.kind = FieldKind::ConstantSphere;
        l.sphere = ConstantSphere{c, r, density};
        return l;
    };
    FieldLeaf box;
    box.box = ConstantBox{Bounds{Vec3(-1.0f), Vec3(1.0f)}, 3.0f};
    struct Case {
        const char* what;
        FieldLeaf field;
        SceneView view;
        std::vector<Ray> rays;
    };
    std::vector<Case> cases;
    const Ray through{Vec3(0.1f, 0.5f, 5.0f), normalize(Vec3(0.0f, -0.05f, -1.0f))};
    for (float sigma : {1e-3f, 1.0f, 10.0f})
        cases.push_back({"a million steps",
                         sphere(Vec3(0.1f, 0.2f, -0.3f), 1.0f, 1.0f),
                         test::transmittanceView(1000000, Vec3(sigma)),
                         {through}});
    const Ray axis{Vec3(0.0f, 0.0f, 5.0f), Vec3(0.0f, 0.0f, -1.0f)};  // chord 2
    cases.push_back({"sigma dt 50",
                     sphere(Vec3(0.0f), 1.0f, 1.0f),
                     test::transmittanceView(1, Vec3(25.0f)),
                     {axis}});
    cases.push_back({"sigma dt 1e4",
                     sphere(Vec3(0.0f), 1.0f, 1.0f),
                     test::transmittanceView(4, Vec3(2e4f)),
                     {axis}});
    const Vec3 far(1.0e6f, -2.0e5f, 5.0e5f);
    cases.push_back({"1e6 from the origin", sphere(far, 100.0f, 1.0f),
                     test::transmittanceView(1000, Vec3(0.01f)), test::raysToward(far)});
    const std::vector<Ray> grazing = test::grazingRays();
    cases.push_back({"grazing a box", box, test::transmittanceView(64), grazing});
    cases.push_back(
        {"grazing a sphere", sphere(Vec3(0.0f), 1.0f, 3.0f), test::transmittanceView(64), grazing});
    for (const Case& c : cases)
        for (Attenuation a : test::kAllVariants) {
            const std::vector<float> gpu = test::deviceTransmittance(c.field, c.view, c.rays, a);
            for (size_t i = 0; i < c.rays.size(); ++i) {
                const float cpu = test::transmittance(c.field, c.view, c.rays[i], a).x;
                const std::string where = std::string(c.what) + ", variant " +
                                          std::to_string(int(a)) + ", ray " + std::to_string(i);
                ASSERT_TRUE(std::isfinite(gpu[i])) << where;
                EXPECT_GE(gpu[i], 0.0f) << where;
                EXPECT_LE(gpu[i], 1.0f) << where;
                if (cpu == 0.0f || cpu == 1.0f)
                    EXPECT_EQ(gpu[i], cpu) << where;
                else
                    EXPECT_NEAR(gpu[i] / cpu, 1.0f, 1e-4f) << where << ": cpu " << cpu;
            }
        }
}

void expectParity(const Image& cpu, const Image& gpu, double rel, const std::string& what)
{
    ASSERT_EQ(cpu.rgba.size(), gpu.rgba.size());
    double worst = 0.0;
    size_t at = 0;
    for (size_t i = 0; i < cpu.rgba.size(); ++i) {
        const double a = cpu.rgba[i], b = gpu.rgba[i];
        ASSERT_TRUE(std::isfinite(b)) << what << " pixel value " << i;
        // Relative, with a floor: pixels near black compare absolutely at rel * 1e-2.
        const double e = std::fabs(a - b) / std::max(std::fabs(a), 1e-2);
        if (e > worst) worst = e, at = i;
    }
    EXPECT_LT(worst, rel) << what << ": worst at value " << at << " cpu " << cpu.rgba[at] << " gpu "
                          << gpu.rgba[at];
}

/// Parity of images whose samples are random draws from the same hash streams: a draw on the
/// other side of a decision (a libm ulp apart) changes a pixel, so 97% of the values match to
/// 1e-3 and the sums to 1%.
void expectMostlyParity(const Image& cpu, const Image& gpu, const std::string& what)
{
    ASSERT_EQ(cpu.rgba.size(), gpu.rgba.size());
    size_t close = 0;
    double sumCpu = 0.0, sumGpu = 0.0;
    for (size_t i = 0; i < cpu.rgba.size(); ++i) {
        const double a = cpu.rgba[i], b = gpu.rgba[i];
        ASSERT_TRUE(std::isfinite(b)) << what << " value " << i;
        close += std::fabs(a - b) <= 1e-3 * std::max(std::fabs(a), 1e-2);
        sumCpu += a;
        sumGpu += b;
    }
    EXPECT_GT(double(close), 0.97 * double(cpu.rgba.size())) << what;
    EXPECT_NEAR(sumGpu / sumCpu, 1.0, 0.01) << what;
    EXPECT_GT(sumCpu, 100.0) << what << ": the medium is visible";
}

/// A shadow strategy as the parity tests run it: per-step with 4 and 8 lanes.
struct StrategyCase {
    ShadowStrategy strategy;
    int stepLanes;
    std::string name() const
    {
        std::string n = strategyName(strategy);
        return strategy == ShadowStrategy::PerStep ? n + " " + std::to_string(stepLanes) : n;
    }
};
const StrategyCase kStrategies[] = {{ShadowStrategy::Inline, 8},
                                    {ShadowStrategy::PerLight, 8},
                                    {ShadowStrategy::PerStep, 4},
                                    {ShadowStrategy::PerStep, 8}};

/// The data/ cloud grid as a scene's density.
DensitySpec cloudGridSpec()
{
    static const auto grid = loadGrid(dataDir() + "/grids/cloud.vdb");
    DensitySpec spec;
    spec.hasGrid = true;
    spec.grid = makeGridField(*grid, 1.0f, true);
    spec.gridOwner = grid;
    return spec;
}

/// A noise cloud of the default scene's radii, threshold and seed as a scene's density.
DensitySpec noiseCloudSpec(float warp)
{
    FieldLeaf noise;
    noise.kind = FieldKind::Noise;
    noise.noise.radii = Vec3(1.4f, 0.75f, 1.0f);
    noise.noise.threshold = 0.35f;
    noise.noise.warp = warp;
    noise.noise.seed = 7;
    DensitySpec spec;
    spec.leaves.push_back(noise);
    return spec;
}

RenderJob parityJob()
{
    RenderJob job;
    job.width = 96;
    job.height = 54;
    job.camera.position = Vec3(0.0f, 0.3f, 4.2f);
    job.camera.lookAt = Vec3(0.0f);
    job.camera.fovDegrees = 42.0f;
    job.medium.sigmaA = Vec3(0.4f);
    job.medium.sigmaS = Vec3(14.0f, 14.5f, 15.0f);
    job.medium.g = 0.4f;
    job.lights.push_back(Light{LightType::Directional, normalize(Vec3(0.5f, 0.8f, 0.35f)), Vec3(),
                               Vec3(1.0f), 5.0f});
    job.lights.push_back(
        Light{LightType::Point, Vec3(), Vec3(-1.5f, -0.9f, 1.3f), Vec3(1.0f, 0.5f, 0.15f), 3.0f});
    job.lights.push_back(Light{LightType::Directional, normalize(Vec3(-0.5f, 0.2f, 0.8f)), Vec3(),
                               Vec3(0.3f), 1.0f});
    job.march.steps = 96;
    job.march.shadowSteps = 16;
    return job;
}

/// `auto` picks per-light for an image smaller than the device with 4 or more lights, per-step
/// for the grid with 1000+ primary and 100+ shadow steps, inline otherwise (stats.device says
/// which, and that auto chose it), and renders what the CPU does.
TEST(Gpu, AutoStrategyFollowsImageSizeAndLights)
{
    REQUIRE_CUDA();
    const DensitySpec spec = cloudGridSpec();
    RenderJob job = parityJob();
    Image cpu, gpu;
    renderCpu(spec, job, cpu);
    RenderStats s = renderCuda(spec, job, gpu, ShadowStrategy::Auto);  // 3 lights
    EXPECT_NE(s.device.find("inline (auto)"), std::string::npos) << s.device;
    expectParity(cpu, gpu, 1e-4, "auto, 3 lights");
    job.lights.push_back(job.lights[0]);
    job.lights.back().intensity = 0.5f;
    renderCpu(spec, job, cpu);
    s = renderCuda(spec, job, gpu, ShadowStrategy::Auto);  // 4 lights, 5184 pixels
    EXPECT_NE(s.device.find("per-light 4 lanes (auto)"), std::string::npos) << s.device;
    expectParity(cpu, gpu, 1e-4, "auto, 4 lights");
    RenderJob deep = job;
    deep.width = 48, deep.height = 27;
    deep.march.steps = 1000, deep.march.shadowSteps = 100;
    renderCpu(spec, deep, cpu);
    s = renderCuda(spec, deep, gpu, ShadowStrategy::Auto);
    EXPECT_NE(s.device.find("per-step 8 lanes (auto)"), std::string::npos) << s.device;
    expectParity(cpu, gpu, 1e-4, "auto, 1000 x 100 steps");
    job.width = 1920, job.height = 1080;  // more pixels than an H100 holds threads
    job.march.steps = 8, job.march.shadowSteps = 2;
    const int sms = probeCuda().multiprocessors;
    s = renderCuda(spec, job, gpu, ShadowStrategy::Auto);
    if (size_t(job.width) * job.height > size_t(2048) * size_t(sms)) {
        EXPECT_NE(s.device.find("inline (auto)"), std::string::npos) << s.device;
    }
}

/// Tiny and huge voxels on the device: a baked constant box of 40 voxels a side at voxel sizes
/// 2e-5 to 1e6, seen by an orthographic camera scaled with it, renders what the CPU renders
/// (tests/test_volume.cpp holds the CPU to the chord's closed form at the same sizes).
TEST(Gpu, TinyAndHugeVoxelsMatchTheCpu)
{
    REQUIRE_CUDA();
    const auto dir = std::filesystem::temp_directory_path() / "vdbmarch-gpu-voxels";
    std::filesystem::create_directories(dir);
    for (double voxel : {2e-5, 1e-3, 1.0, 1e3, 1e6}) {
        const float v = float(voxel);
        DensitySpec box;
        FieldLeaf leaf;
        leaf.box = ConstantBox{Bounds{Vec3(-20.0f * v), Vec3(19.0f * v)}, 1.0f};
        box.leaves.push_back(leaf);
        const std::string file = (dir / "box.vdb").string();
        bakeToVdb(box, voxel, file);
        const auto grid = loadGrid(file);
        DensitySpec spec;
        spec.hasGrid = true;
        spec.grid = makeGridField(*grid, 1.0f, true);
        spec.gridOwner = grid;
        RenderJob job = parityJob();
        job.camera.projection = Projection::Orthographic;
        job.camera.position = Vec3(3.0f * v, 5.0f * v, 60.0f * v);
        job.camera.lookAt = Vec3(0.0f);
        job.camera.frameWidth = 70.0f * v;
        job.medium.sigmaA = Vec3(0.01f / v);
        job.medium.sigmaS = Vec3(0.04f / v, 0.05f / v, 0.06f / v);
        for (Light& l : job.lights)
            if (l.type == LightType::Point) l.position = l.position * v, l.intensity *= v * v;
        Image cpu, gpu;
        renderCpu(spec, job, cpu);
        renderCuda(spec, job, gpu);
        expectParity(cpu, gpu, 1e-4, "voxel " + std::to_string(voxel));
    }
    std::filesystem::remove_all(dir);
}

TEST(Gpu, GridRenderMatchesCpu)
{
    REQUIRE_CUDA();
    const DensitySpec spec = cloudGridSpec();
    for (Attenuation a : test::kAllVariants)
        for (bool jitter : {false, true})
            for (const StrategyCase& sc : kStrategies) {
                RenderJob job = parityJob();
                job.march.attenuation = a;
                job.march.jitter = jitter;
                job.stepLanes = sc.stepLanes;
                Image cpu, gpu;
                const RenderStats cs = renderCpu(spec, job, cpu);
                const RenderStats gs = renderCuda(spec, job, gpu, sc.strategy);
                const std::string what =
                    "variant " + std::to_string(int(a)) + (jitter ? " jitter " : " ") + sc.name();
                expectParity(cpu, gpu, 1e-4, what);
                EXPECT_EQ(cs.densitySamples, gs.densitySamples) << what;
                EXPECT_EQ(cs.shadowSamples, gs.shadowSamples) << what;
            }
}

/// The stats say what the device held: the grid's upload as density/grid.h counts it and the
/// frame, within the allocator's rounding; the upload took time; cudaMemory reports the
/// device's memory.
TEST(Gpu, StatsReportTheDeviceMemoryAndTheUpload)
{
    REQUIRE_CUDA();
    const DensitySpec spec = cloudGridSpec();
    RenderJob job = parityJob();
    job.width = 1920, job.height = 1080;  // a frame of 32 MiB
    job.march.steps = 16;
    Image image;
    const RenderStats s = renderCuda(spec, job, image, ShadowStrategy::Auto);
    const uint64_t held = deviceBytes(spec.grid) + uint64_t(job.width) * job.height * 16;
    EXPECT_GE(s.deviceBytes, held);
    EXPECT_LE(s.deviceBytes, held + (64u << 20));
    EXPECT_GT(s.setupSeconds, 0.0);
    const CudaMemory m = cudaMemory();
    EXPECT_GT(m.totalBytes, held);
    EXPECT_LE(m.freeBytes, m.totalBytes);
    std::printf("device memory: %.1f MiB held of %.0f MiB, upload %.4f s\n",
                double(s.deviceBytes) / (1 << 20), double(m.totalBytes) / (1 << 20),
                s.setupSeconds);
}

/// A scene uploaded ahead of its render (uploadCuda) renders what an upload at the render gives,
/// bit for bit, and holds the same memory. So does a scene uploaded on another thread while a
/// long render runs, and that render too: the upload's stream and the render's keep apart.
TEST(Gpu, AnUploadAheadRendersAsAnUploadAtTheRender)
{
    REQUIRE_CUDA();
    const DensitySpec spec = cloudGridSpec();
    const RenderJob job = parityJob();
    Image atRender, ahead;
    const RenderStats rs = renderCuda(spec, job, atRender);
    const CudaUpload upload = uploadCuda(spec, job);
    const RenderStats as = renderCuda(spec, job, ahead, ShadowStrategy::Auto, {}, &upload);
    EXPECT_FALSE(rs.uploadedAhead);
    EXPECT_TRUE(as.uploadedAhead);
    EXPECT_GT(upload.bytes, deviceBytes(spec.grid));
    EXPECT_EQ(rs.deviceBytes, as.deviceBytes);
    EXPECT_EQ(as.uploadSeconds, upload.seconds);
    EXPECT_EQ(atRender.rgba, ahead.rgba);
    EXPECT_EQ(rs.densitySamples, as.densitySamples);

    RenderJob wide = job;  // about 50 ms of kernels on an H100
    wide.width = 1920, wide.height = 1080;
    RenderJob other = job;  // another scene: its lights are in the upload
    other.lights[0].intensity = 9.0f;
    other.lights.pop_back();
    Image wideAlone, otherAlone;
    renderCuda(spec, wide, wideAlone);
    renderCuda(spec, other, otherAlone);
    CudaUpload otherUpload;
    std::string uploadError;
    std::atomic<int> bands{0};
    Image wideBeside, otherAhead;
    std::thread uploader([&] {
        while (bands == 0) std::this_thread::yield();  // the render's first band has ended
        try {
            otherUpload = uploadCuda(spec, other);
        } catch (const std::exception& e) {
            uploadError = e.what();
        }
    });
    try {
        renderCuda(spec, wide, wideBeside, ShadowStrategy::Auto, [&](double) { ++bands; });
    } catch (...) {
        bands = 1;
        uploader.join();
        throw;
    }
    uploader.join();
    ASSERT_EQ(uploadError, "");
    ASSERT_TRUE(otherUpload.scene);
    renderCuda(spec, other, otherAhead, ShadowStrategy::Auto, {}, &otherUpload);
    EXPECT_GT(bands, 1);
    EXPECT_EQ(wideAlone.rgba, wideBeside.rgba);
    EXPECT_EQ(otherAlone.rgba, otherAhead.rgba);
}

/// Renders job on the CPU and, with `strategy`, on the device: stats.device names `label` (e.g.
/// "per-step 8 lanes"), and the image and both sample counts are the CPU's.
void expectStrategyMatchesCpu(const DensitySpec& spec, const RenderJob& job,
                              ShadowStrategy strategy, const std::string& label,
                              const std::string& what)
{
    Image cpu, gpu;
    const RenderStats cs = renderCpu(spec, job, cpu);
    const RenderStats gs = renderCuda(spec, job, gpu, strategy);
    EXPECT_NE(gs.device.find(label), std::string::npos) << what << ": " << gs.device;
    expectParity(cpu, gpu, 1e-4, what);
    EXPECT_EQ(cs.densitySamples, gs.densitySamples) << what;
    EXPECT_EQ(cs.shadowSamples, gs.shadowSamples) << what;
}

/// Per-step on the device: rays with fewer lit steps than lanes, a lane's worth, one more, and
/// many, with two samples a pixel and with the cutoff, render what the CPU does with the same
/// samples; stats.device names the strategy. With no lights, or another estimator, it renders
/// inline and says so.
TEST(Gpu, PerStepDealsEveryLitStepOnce)
{
    REQUIRE_CUDA();
    const DensitySpec spec = cloudGridSpec();
    for (int lanes : {4, 8})
        for (int steps : {1, 3, 4, 8, 9, 100})
            for (float cutoff : {0.0f, 0.1f}) {
                RenderJob job = parityJob();
                job.lights.resize(1);
                job.march.steps = steps;
                job.march.spp = 2;
                job.march.cutoff = cutoff;
                job.stepLanes = lanes;
                expectStrategyMatchesCpu(spec, job, ShadowStrategy::PerStep,
                                         "per-step " + std::to_string(lanes) + " lanes",
                                         std::to_string(lanes) + " lanes, " +
                                             std::to_string(steps) + " steps, cutoff " +
                                             std::to_string(cutoff));
            }
    RenderJob job = parityJob();
    job.lights.clear();
    Image image;
    RenderStats s = renderCuda(spec, job, image, ShadowStrategy::PerStep);
    EXPECT_EQ(s.device.find("per-step"), std::string::npos) << s.device;
    job = parityJob();
    job.march.estimator = Estimator::Adaptive;
    s = renderCuda(spec, job, image, ShadowStrategy::PerStep);
    EXPECT_NE(s.device.find("inline (per-step is built for the march estimator only)"),
              std::string::npos)
        << s.device;
}

/// The kernel takes pixels in 8 x 4 tiles: images whose sides are not multiples of the tile
/// (the last column and row of tiles padded), and smaller than one tile, come out whole.
TEST(Gpu, ImageSidesOffTheTileMatchCpu)
{
    REQUIRE_CUDA();
    const DensitySpec spec = cloudGridSpec();
    const std::pair<int, int> sizes[] = {{1, 1}, {7, 3}, {9, 5}, {93, 51}};
    for (const auto& [w, h] : sizes)
        for (const StrategyCase& sc : kStrategies) {
            RenderJob job = parityJob();
            job.width = w, job.height = h;
            job.stepLanes = sc.stepLanes;
            job.camera.fovDegrees = 20.0f;  // the cloud across the whole of small images
            Image cpu, gpu;
            const RenderStats cs = renderCpu(spec, job, cpu);
            const RenderStats gs = renderCuda(spec, job, gpu, sc.strategy);
            const std::string what = std::to_string(w) + "x" + std::to_string(h) + " " + sc.name();
            ASSERT_EQ(gpu.width, w) << what;
            ASSERT_EQ(gpu.height, h) << what;
            expectParity(cpu, gpu, 1e-4, what);
            EXPECT_EQ(cs.densitySamples, gs.densitySamples) << what;
        }
}

/// A window of the frame renders on the device what the CPU renders there, and what the
/// device renders there as part of the whole frame.
TEST(Gpu, WindowsMatchCpuAndTheWholeFrame)
{
    REQUIRE_CUDA();
    const DensitySpec spec = cloudGridSpec();
    RenderJob job = parityJob();
    job.width = 96, job.height = 54;
    Image whole;
    renderCuda(spec, job, whole);
    for (const PixelWindow w : {PixelWindow{13, 7, 40, 21}, PixelWindow{95, 0, 1, 54}}) {
        job.window = w;
        Image cpu, gpu;
        renderCpu(spec, job, cpu);
        renderCuda(spec, job, gpu);  // auto: the whole frame's plan (planShadows)
        ASSERT_EQ(gpu.width, w.width);
        ASSERT_EQ(gpu.height, w.height);
        expectParity(cpu, gpu, 1e-4, "window");
        for (int y = 0; y < w.height; ++y)
            for (int x = 0; x < w.width; ++x)
                for (int c = 0; c < 4; ++c)
                    ASSERT_EQ(gpu.rgba[(size_t(y) * w.width + x) * 4 + c],
                              whole.rgba[(size_t(y + w.y) * job.width + x + w.x) * 4 + c])
                        << "pixel " << x << "," << y;
    }
}

/// Frames of more pixels than one launch takes (bands of 2^20 threads: 1500x800 is two bands
/// inline, five with per-step's 4 lanes) render what the CPU does, every band in its place.
TEST(Gpu, FramesOverSeveralBandsMatchCpu)
{
    REQUIRE_CUDA();
    const DensitySpec spec = cloudGridSpec();
    for (const StrategyCase& sc :
         {StrategyCase{ShadowStrategy::Inline, 8}, StrategyCase{ShadowStrategy::PerStep, 4}}) {
        RenderJob job = parityJob();
        job.width = 1500, job.height = 800;
        job.march.steps = 24;
        job.march.shadowSteps = 6;
        job.stepLanes = sc.stepLanes;
        Image cpu, gpu;
        const RenderStats cs = renderCpu(spec, job, cpu);
        const RenderStats gs = renderCuda(spec, job, gpu, sc.strategy);
        expectParity(cpu, gpu, 1e-4, "1500x800 " + sc.name());
        EXPECT_EQ(cs.densitySamples, gs.densitySamples) << sc.name();
        EXPECT_GT(gs.densitySamples, 0u) << sc.name();
    }
}

/// The copy back itself (march/frame_stage.h): frames of one float4, of 480x270 (one piece),
/// of 4 MiB + 16 B (four pieces) and of 41.6 MB (pieces of 8 MiB round the ring of four slots)
/// come back value for value, over a host buffer filled with NaN.
TEST(Gpu, CopyFrameToHostIsWholeForEveryFrameSize)
{
    REQUIRE_CUDA();
    const size_t sizes[] = {16, size_t(480) * 270 * 16, (size_t(4) << 20) + 16,
                            size_t(2600) * 1000 * 16};
    for (size_t bytes : sizes) {
        const size_t n = bytes / sizeof(float);
        std::vector<float> pattern(n);
        for (size_t i = 0; i < n; ++i) pattern[i] = float(i % 1000003) + 0.25f;
        void* device = nullptr;
        ASSERT_EQ(cudaMalloc(&device, bytes), cudaSuccess);
        ASSERT_EQ(cudaMemcpy(device, pattern.data(), bytes, cudaMemcpyHostToDevice), cudaSuccess);
        std::vector<float> host(n, std::nanf(""));
        copyFrameToHost(host.data(), device, bytes);
        size_t wrong = 0;
        for (size_t i = 0; i < n; ++i) wrong += !(host[i] == pattern[i]);
        EXPECT_EQ(wrong, 0u) << bytes << " bytes";
        cudaFree(device);
    }
}

/// The frame comes back through a ring of four 8 MiB page-locked slots (march/frame_stage.cu):
/// a 2600 x 1000 frame (41.6 MB) takes five pieces, the fifth through the first slot again, and
/// must arrive whole and in order; a smaller frame into the same Image afterwards too.
TEST(Gpu, FramesLargerThanTheCopyStageComeBackWhole)
{
    REQUIRE_CUDA();
    const DensitySpec spec = cloudGridSpec();
    RenderJob job = parityJob();
    job.width = 2600, job.height = 1000;
    job.march.steps = 12;
    job.march.shadowSteps = 3;
    Image cpu, gpu;
    // NaN where the copy might leave a piece out (the Image's memory is reused as it is).
    gpu.rgba.assign(size_t(2600) * 1000 * 4, std::nanf(""));
    const RenderStats cs = renderCpu(spec, job, cpu);
    const RenderStats gs = renderCuda(spec, job, gpu);
    ASSERT_EQ(gpu.rgba.size(), size_t(2600) * 1000 * 4);
    expectParity(cpu, gpu, 1e-4, "2600x1000");
    EXPECT_EQ(cs.densitySamples, gs.densitySamples);
    job.width = 93, job.height = 51;
    Image small;
    renderCpu(spec, job, small);
    std::fill(gpu.rgba.begin(), gpu.rgba.end(), std::nanf(""));
    renderCuda(spec, job, gpu);
    ASSERT_EQ(gpu.rgba.size(), size_t(93) * 51 * 4);
    expectParity(small, gpu, 1e-4, "93x51 into the same Image");
}

TEST(Gpu, ProceduralRenderMatchesCpu)
{
    REQUIRE_CUDA();
    DensitySpec spec;
    FieldLeaf noise;
    noise.kind = FieldKind::Noise;
    noise.noise.radii = Vec3(1.4f, 0.75f, 1.0f);
    noise.noise.frequency = 1.3f;
    noise.noise.amplitude = 0.6f;
    noise.noise.threshold = 0.35f;
    noise.noise.warp = 0.35f;
    noise.noise.seed = 7;
    spec.leaves.push_back(noise);
    for (int fields : {1, 2}) {
        if (fields == 2) {
            FieldLeaf fog;
            fog.kind = FieldKind::LayeredFog;
            fog.fog.box = Bounds{Vec3(-2.0f, -1.0f, -2.0f), Vec3(2.0f, 0.0f, 2.0f)};
            fog.fog.layers[0] = FogLayer{0.3f, -1.0f, 0.4f};
            fog.fog.count = 1;
            spec.leaves.push_back(fog);
        }
        for (const StrategyCase& sc : kStrategies) {
            RenderJob job = parityJob();
            job.stepLanes = sc.stepLanes;
            Image cpu, gpu;
            renderCpu(spec, job, cpu);
            renderCuda(spec, job, gpu, sc.strategy);
            expectParity(cpu, gpu, 1e-4, std::to_string(fields) + " field(s) " + sc.name());
        }
    }
}

/// An emitting medium on the device: the same image as the CPU for the grid and a procedural
/// field, uniform, through an emission field and through a temperature field, with and without
/// lights, for the march (exact parity) and ratio tracking (the same hash streams, so the same
/// image too); the per-light strategy asked for falls back to inline.
TEST(Gpu, EmissionMatchesCpu)
{
    REQUIRE_CUDA();
    DensitySpec noise;
    FieldLeaf leaf;
    leaf.kind = FieldKind::Noise;
    leaf.noise.radii = Vec3(1.0f);
    leaf.noise.threshold = 0.3f;
    leaf.noise.seed = 3;
    noise.leaves.push_back(leaf);
    FieldLeaf hot = leaf;  // a temperature or emission field unlike the density
    hot.noise.seed = 11;
    hot.noise.threshold = 0.0f;
    for (bool useGrid : {true, false}) {
        const DensitySpec spec = useGrid ? cloudGridSpec() : noise;
        for (Estimator e : {Estimator::March, Estimator::Ratio}) {
            for (bool lit : {true, false}) {
                // Uniform, an emission field, a temperature field, and (grid) a temperature
                // grid: the density grid itself.
                for (int source = 0; source < (useGrid ? 4 : 3); ++source) {
                    RenderJob job = parityJob();
                    job.medium.sigmaA = Vec3(4.0f);
                    job.medium.emission = Vec3(1.5f, 0.6f, 0.2f);
                    if (source == 1) job.emitter = fieldEmitter(hot);
                    if (source == 2) job.emitter = temperatureEmitter(hot, 2500.0f, 0.0f);
                    if (source == 3)
                        job.emitter = temperatureEmitter(EmissionSource(spec.grid, spec.gridOwner),
                                                         2500.0f / spec.grid.maxValue, 0.0f);
                    job.march.estimator = e;
                    if (!lit) job.lights.clear();
                    Image cpu, gpu;
                    renderCpu(spec, job, cpu);
                    const RenderStats gs = renderCuda(spec, job, gpu, ShadowStrategy::PerLight);
                    const std::string what = std::string(useGrid ? "grid " : "noise ") +
                                             estimatorName(e) + (lit ? " lit" : " unlit") +
                                             " emitter " + std::to_string(source);
                    if (lit) {
                        EXPECT_NE(gs.device.find("inline"), std::string::npos) << gs.device;
                    }
                    // A ratio-tracked shadow ray plays roulette, which a logf ulp can flip.
                    if (lit && e == Estimator::Ratio)
                        expectMostlyParity(cpu, gpu, what);
                    else
                        expectParity(cpu, gpu, 1e-4, what);
                }
            }
        }
    }
    RenderJob pow = parityJob();
    pow.medium.emission = Vec3(1.0f);
    pow.march.attenuation = Attenuation::Pow;
    Image gpu;
    EXPECT_THROW(renderCuda(noise, pow, gpu), std::invalid_argument);
}

/// The path transport on the device: the white furnace is 1 in every pixel (grey: exactly, to
/// rounding), and a lit, emitting cloud's image has the CPU's mean within the noise. The hash
/// streams are the same, so most pixels match; a decision taken the other way (a libm ulp)
/// sends a path elsewhere, which only a statistical test can judge.
TEST(Gpu, PathTracingMatchesCpu)
{
    REQUIRE_CUDA();
    const DensitySpec spec = cloudGridSpec();
    RenderJob job = parityJob();
    job.lights.clear();
    job.medium.sigmaA = Vec3(0.0f);
    job.medium.sigmaS = Vec3(12.0f);
    job.march.transport = Transport::Path;
    job.march.bounces = 1000000;
    job.environment = constantEnvironment(Vec3(1.0f));
    Image gpu;
    const RenderStats fs = renderCuda(spec, job, gpu);
    EXPECT_NE(fs.device.find("inline"), std::string::npos) << fs.device;
    for (size_t i = 0; i < gpu.rgba.size(); ++i)
        if (i % 4 != 3) {
            ASSERT_NEAR(gpu.rgba[i], 1.0f, 1e-5f) << "furnace, value " << i;
        }
    for (bool emits : {false, true}) {
        job = parityJob();
        job.march.transport = Transport::Path;
        job.march.bounces = 16;
        job.march.spp = 4;
        job.environment = constantEnvironment(Vec3(0.1f, 0.2f, 0.4f));
        if (emits) job.medium.emission = Vec3(1.5f, 0.6f, 0.2f);
        Image cpu;
        renderCpu(spec, job, cpu);
        renderCuda(spec, job, gpu);
        const size_t n = cpu.rgba.size();
        size_t same = 0;
        for (int c = 0; c < 4; ++c) {
            double sum = 0.0, sum2 = 0.0;
            for (size_t i = c; i < n; i += 4) {
                const double d = double(gpu.rgba[i]) - cpu.rgba[i];
                ASSERT_TRUE(std::isfinite(d)) << "value " << i;
                sum += d, sum2 += d * d;
                same += std::fabs(d) <= 1e-4 * std::max(1.0, std::fabs(double(cpu.rgba[i])));
            }
            const double m = sum / double(n / 4);
            const double se =
                std::sqrt(std::max(0.0, sum2 / double(n / 4) - m * m) / double(n / 4));
            EXPECT_NEAR(m, 0.0, 4.0 * se + 1e-6)
                << (emits ? "emitting" : "lit") << " channel " << c;
        }
        EXPECT_GT(double(same), 0.9 * double(n)) << (emits ? "emitting" : "lit");
    }
}

/// Mesh-bounded media on the device: the same BVH traversal and inside intervals as the CPU,
/// so the same image and exactly the same sample counts (steps are taken per interval), for a
/// grid and for a procedural field, bounded by one mesh and by two disjoint ones.
TEST(Gpu, MeshBoundedRenderMatchesCpu)
{
    REQUIRE_CUDA();
    TriangleMesh two = makeIcosphere(Vec3(-0.5f, 0.0f, 0.2f), 0.7f, 4);
    const TriangleMesh cube = makeCube(Vec3(0.2f, -0.6f, -0.5f), Vec3(1.3f, 0.5f, 0.6f));
    const uint32_t base = uint32_t(two.vertices.size());
    two.vertices.insert(two.vertices.end(), cube.vertices.begin(), cube.vertices.end());
    for (uint32_t i : cube.indices) two.indices.push_back(base + i);
    const MeshBvh bvh = buildBvh(two);
    for (bool useGrid : {true, false}) {
        DensitySpec spec;
        if (useGrid) {
            spec = cloudGridSpec();
        } else {
            FieldLeaf box;
            box.kind = FieldKind::ConstantBox;
            box.box = ConstantBox{Bounds{Vec3(-2.0f), Vec3(2.0f)}, 1.5f};
            spec.leaves.push_back(box);
        }
        spec.hasBounds = true;
        spec.bounds = bvh.view();
        for (const StrategyCase& sc : kStrategies) {
            RenderJob job = parityJob();
            job.march.steps = 24;
            job.march.shadowSteps = 8;
            job.stepLanes = sc.stepLanes;
            Image cpu, gpu;
            const RenderStats cs = renderCpu(spec, job, cpu);
            const RenderStats gs = renderCuda(spec, job, gpu, sc.strategy);
            const std::string what = std::string(useGrid ? "grid " : "box ") + sc.name();
            expectParity(cpu, gpu, 1e-4, what);
            EXPECT_EQ(cs.densitySamples, gs.densitySamples) << what;
            EXPECT_EQ(cs.shadowSamples, gs.shadowSamples) << what;
            double alpha = 0.0;
            for (size_t i = 3; i < cpu.rgba.size(); i += 4) alpha += cpu.rgba[i];
            EXPECT_GT(alpha, 10.0) << what << ": the bounded medium is visible";
        }
    }
}

/// A scene without lights runs the kernel without shadow code: same alpha as the CPU, no
/// shadow samples.
TEST(Gpu, NoLightsTakesNoShadowSamples)
{
    REQUIRE_CUDA();
    DensitySpec spec;
    FieldLeaf leaf;
    leaf.kind = FieldKind::ConstantSphere;
    leaf.sphere = ConstantSphere{Vec3(), 1.0f, 2.0f};
    spec.leaves.push_back(leaf);
    RenderJob job = parityJob();
    job.lights.clear();
    Image cpu, gpu;
    renderCpu(spec, job, cpu);
    const RenderStats s = renderCuda(spec, job, gpu);
    EXPECT_EQ(s.shadowSamples, 0u);
    expectParity(cpu, gpu, 1e-5, "no lights");
}

/// The other estimators on the device. Adaptive steps are deterministic: the same image and
/// sample counts as the CPU. Ratio and delta tracking draw the same streams on both sides, but
/// the device's logf may place a collision an ulp away and so flip a rare decision: nearly every
/// value agrees to 1e-3 and the image means agree to 1%.
TEST(Gpu, EstimatorsMatchCpu)
{
    REQUIRE_CUDA();
    for (bool useGrid : {true, false}) {
        const DensitySpec spec = useGrid ? cloudGridSpec() : noiseCloudSpec(0.0f);
        for (Estimator e : {Estimator::Adaptive, Estimator::Ratio, Estimator::Delta}) {
            RenderJob job = parityJob();
            job.medium.sigmaS = Vec3(14.0f);  // grey, for delta tracking
            job.march.estimator = e;
            job.march.stepDepth = 0.2f;
            job.march.spp = 4;
            Image cpu, gpu;
            const RenderStats cs = renderCpu(spec, job, cpu);
            const RenderStats gs = renderCuda(spec, job, gpu, ShadowStrategy::PerLight);
            const std::string what = std::string(useGrid ? "grid " : "noise ") + estimatorName(e);
            if (e == Estimator::Adaptive) {
                expectParity(cpu, gpu, 1e-4, what);
                EXPECT_EQ(cs.densitySamples, gs.densitySamples) << what;
                continue;
            }
            expectMostlyParity(cpu, gpu, what);
            EXPECT_NE(gs.device.find("inline"), std::string::npos) << what << ": " << gs.device;
        }
    }
}

/// Russian roulette on transmittance and on shadow rays (march and adaptive, as the defaults
/// play them) renders on the device what it does on the CPU, with every shadow strategy, on the
/// grid and on the noise. Both draw from the same hashes, but a draw a libm ulp from its
/// decision can go the other way on one of them, so the images compare as random ones do
/// (expectMostlyParity); the samples agree within 1% and are fewer than the plain march's.
TEST(Gpu, RouletteMatchesCpu)
{
    REQUIRE_CUDA();
    for (bool useGrid : {true, false}) {
        const DensitySpec spec = useGrid ? cloudGridSpec() : noiseCloudSpec(0.35f);
        for (Estimator e : {Estimator::March, Estimator::Adaptive})
            for (const StrategyCase& sc : kStrategies) {
                // per-step is built for the march estimator only (it falls back to inline).
                if (e == Estimator::Adaptive && sc.strategy == ShadowStrategy::PerStep) continue;
                RenderJob job = parityJob();
                job.march.estimator = e;
                job.march.stepDepth = 0.2f;
                job.march.spp = 2;
                job.stepLanes = sc.stepLanes;
                Image plainImage, cpu, gpu;
                const RenderStats plain = renderCpu(spec, job, plainImage);
                job.march.roulette = 0.1f;
                job.march.shadowRoulette = 0.1f;
                const RenderStats cs = renderCpu(spec, job, cpu);
                const RenderStats gs = renderCuda(spec, job, gpu, sc.strategy);
                const std::string what =
                    std::string(useGrid ? "grid " : "noise ") + estimatorName(e) + " " + sc.name();
                expectMostlyParity(cpu, gpu, what);
                EXPECT_NEAR(double(gs.densitySamples) / double(cs.densitySamples), 1.0, 0.01)
                    << what;
                EXPECT_LT(double(cs.densitySamples), 0.9 * double(plain.densitySamples)) << what;
            }
    }
}

/// The environment on the device: a gradient sky and a lat-long map with a bright texel, lit
/// by lights or by the environment alone, with every shadow strategy (single scattering, march
/// and ratio) and the path transport, render what the CPU does.
TEST(Gpu, EnvironmentMatchesCpu)
{
    REQUIRE_CUDA();
    std::vector<Vec3> texels(64 * 32, Vec3(0.1f, 0.15f, 0.3f));
    texels[6 * 64 + 40] = Vec3(400.0f, 350.0f, 300.0f);
    const EnvironmentSpec skies[] = {
        gradientEnvironment(Vec3(0.2f, 0.4f, 1.0f), Vec3(0.9f, 0.8f, 0.7f)),
        mapEnvironment(texels, 64, 32, 1.0f, 30.0f)};
    const DensitySpec spec = cloudGridSpec();
    for (const EnvironmentSpec& sky : skies) {
        const std::string name = nameIn(kEnvironmentTypeNames, sky.type);
        for (bool lit : {true, false}) {
            for (const StrategyCase& c : kStrategies) {
                RenderJob job = parityJob();
                job.environment = sky;
                job.environment.samples = 2;
                job.stepLanes = c.stepLanes;
                if (!lit) job.lights.clear();
                Image cpu, gpu;
                renderCpu(spec, job, cpu);
                renderCuda(spec, job, gpu, c.strategy);
                expectMostlyParity(cpu, gpu, name + (lit ? " lit " : " unlit ") + c.name());
            }
        }
        RenderJob job = parityJob();
        job.environment = sky;
        job.march.estimator = Estimator::Ratio;
        job.march.spp = 4;
        Image cpu, gpu;
        renderCpu(spec, job, cpu);
        renderCuda(spec, job, gpu);
        expectMostlyParity(cpu, gpu, name + " ratio");
        job = parityJob();
        job.environment = sky;
        job.march.transport = Transport::Path;
        job.march.bounces = 8;
        job.march.spp = 4;
        renderCpu(spec, job, cpu);
        renderCuda(spec, job, gpu);
        for (int c = 0; c < 4; ++c) {
            const test::ChannelMean m = test::channelMean(gpu, c, &cpu);
            EXPECT_NEAR(m.mean, 0.0, 4.0 * m.stderr_ + 1e-6) << name << " path channel " << c;
        }
    }
}

TEST(Gpu, AbsurdJobsAreRefusedCleanly)
{
    REQUIRE_CUDA();
    DensitySpec spec;
    spec.leaves.push_back(FieldLeaf{});
    spec.leaves[0].box = ConstantBox{Bounds{Vec3(-1.0f), Vec3(1.0f)}, 1.0f};
    RenderJob job;
    job.width = 0;
    Image image;
    EXPECT_THROW(renderCuda(spec, job, image), std::invalid_argument);
}

}  // namespace
}  // namespace vdbm
