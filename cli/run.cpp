// The render run shared by the command line and the Python module (run.h).
#include "cli/run.h"

#include "cli/layers.h"

#include "cli/image_io.h"
#include "cli/work_estimate.h"
#include "march/transport_plan.h"

#include <sys/resource.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <sstream>
#include <stdexcept>

namespace vdbm {

namespace {

Vec3 parseVec3(const std::string& text, const char* flag)
{
    Vec3 v;
    char c1 = 0, c2 = 0;
    std::istringstream in(text);
    if (!(in >> v.x >> c1 >> v.y >> c2 >> v.z) || c1 != ',' || c2 != ',' || !in.eof())
        throw std::invalid_argument(std::string(flag) + ": expected X,Y,Z, got '" + text + "'");
    return v;
}

/// A radiance on the command line: one number (grey) or R,G,B, each finite and >= 0.
Vec3 parseRadiance(const std::string& text, const char* flag)
{
    Vec3 v;
    if (text.find(',') == std::string::npos) {
        std::istringstream in(text);
        float grey = 0.0f;
        if (!(in >> grey) || !in.eof())
            throw std::invalid_argument(std::string(flag) +
                                        ": expected R,G,B or one number, got '" + text + "'");
        v = Vec3(grey);
    } else {
        v = parseVec3(text, flag);
    }
    if (!(minComponent(v) >= 0.0f && maxComponent(v) <= 1e12f))
        throw std::invalid_argument(std::string(flag) +
                                    ": radiance must be >= 0 and at most 1e12, got '" + text + "'");
    return v;
}

/// --env: a lat-long EXR map (a name ending in .exr), else a constant radiance.
EnvironmentSpec parseEnvironment(const std::string& text)
{
    const std::string ext = ".exr";
    if (text.size() < ext.size() || text.compare(text.size() - ext.size(), ext.size(), ext) != 0)
        return constantEnvironment(parseRadiance(text, "--env"));
    try {
        return loadEnvironmentMap(text, 1.0f, 0.0f);
    } catch (const ImageError& e) {
        throw std::invalid_argument(std::string("--env: ") + e.what());
    }
}

/// --ms-approx: "octaves=K" with optional ",a=A,b=B,c=C" (Octaves).
Octaves parseOctaves(const std::string& text)
{
    Octaves o;
    const auto bad = [&](const std::string& why) {
        return std::invalid_argument("--ms-approx: " + why +
                                     " (expected octaves=K[,a=A][,b=B][,c=C]"
                                     ", got '" +
                                     text + "')");
    };
    std::istringstream in(text);
    std::string item;
    bool counted = false;
    while (std::getline(in, item, ',')) {
        const auto eq = item.find('=');
        if (eq == std::string::npos) throw bad("'" + item + "' has no value");
        const std::string key = item.substr(0, eq), value = item.substr(eq + 1);
        char* end = nullptr;
        const double v = std::strtod(value.c_str(), &end);
        if (value.empty() || *end || !std::isfinite(v))
            throw bad("'" + value + "' is not a number");
        if (key == "octaves") {
            if (v != std::floor(v) || v < 2 || v > 64) throw bad("octaves must be 2 to 64");
            o.count = int(v);
            counted = true;
        } else if (key == "a" || key == "b" || key == "c") {
            if (!(v >= (key == "c" ? 0.0 : 1e-6) && v <= 1.0))
                throw bad(key + (key == "c" ? " must be in [0, 1]" : " must be in (0, 1]"));
            (key == "a" ? o.a : key == "b" ? o.b : o.c) = float(v);
        } else {
            throw bad("unknown key '" + key + "'");
        }
    }
    if (!counted) throw bad("octaves=K missing");
    return o;
}

/// The process's peak resident memory in bytes (0 where it cannot be asked).
uint64_t peakHostBytes()
{
    rusage u{};
    return getrusage(RUSAGE_SELF, &u) == 0 ? uint64_t(u.ru_maxrss) * 1024 : 0;
}

}  // namespace

bool isGridFile(const std::string& path)
{
    auto ends = [&](const char* ext) {
        const std::string e(ext);
        return path.size() >= e.size() && path.compare(path.size() - e.size(), e.size(), e) == 0;
    };
    return ends(".vdb") || ends(".nvdb");
}

SceneOptions sceneOptionsFor(const RenderOptions& o, int frame)
{
    SceneOptions so;
    so.grid.nan = o.nanToZero ? NanPolicy::ReplaceWithZero : NanPolicy::Refuse;
    so.grid.brickTable = false;  // prepareScene builds it where the render pays for it
    so.skipEmpty = !o.noSkip;
    so.frame = frame;
    return so;
}

Scene loadInput(const RenderOptions& o, int frame)
{
    if (!o.gridName.empty() && !isGridFile(o.input))
        throw std::invalid_argument(o.input +
                                    ": --grid picks a grid of a .vdb or .nvdb input; in a scene, "
                                    "name it in the density's \"grid\" key");
    const SceneOptions so = sceneOptionsFor(o, frame);
    return isGridFile(o.input) ? sceneForGrid(o.input, o.gridName, so) : loadScene(o.input, so);
}

void applyOverrides(const RenderOptions& o, Scene& scene)
{
    RenderJob& job = scene.job;
    if (!o.resolution.empty()) {
        int w = 0, h = 0;
        char x = 0, extra = 0;
        if (std::sscanf(o.resolution.c_str(), "%d%c%d%c", &w, &x, &h, &extra) != 3 ||
            (x != 'x' && x != 'X') || w < 1 || h < 1 || w > 65536 || h > 65536)
            throw std::invalid_argument("--res: expected WxH between 1x1 and 65536x65536, got '" +
                                        o.resolution + "'");
        job.width = w;
        job.height = h;
    }
    if (o.steps) job.march.steps = *o.steps, job.march.stepSize = 0.0f, scene.stepVoxels = 0.0f;
    if (o.shadowSteps)
        job.march.shadowSteps = *o.shadowSteps, job.march.shadowStepSize = 0.0f,
        scene.shadowStepVoxels = 0.0f;
    if (o.stepVoxels || o.shadowStepVoxels) {
        if (!scene.grid) throw std::invalid_argument("--step-voxels needs a grid density");
        if (o.stepVoxels) scene.stepVoxels = *o.stepVoxels;
        if (o.shadowStepVoxels) scene.shadowStepVoxels = *o.shadowStepVoxels;
        applyVoxelSteps(scene);
    }
    if (o.spp) job.march.spp = *o.spp;
    if (o.seed) job.march.seed = uint32_t(*o.seed);
    if (o.cutoff) job.march.cutoff = *o.cutoff;
    if (o.roulette) scene.roulette = *o.roulette;
    if (o.shadowRoulette) scene.shadowRoulette = *o.shadowRoulette;
    if (o.minDensity) job.march.minDensity = *o.minDensity;
    if (o.jitter) job.march.jitter = true;
    if (!o.attenuation.empty()) job.march.attenuation = attenuationFromName(o.attenuation);
    if (!o.estimator.empty()) job.march.estimator = estimatorFromName(o.estimator);
    if (o.stepDepth) job.march.stepDepth = *o.stepDepth;
    if (o.bounces) {
        job.march.bounces = *o.bounces;
        if (o.transport.empty())
            job.march.transport = transportForBounces(*o.bounces, job.march.transport);
    }
    if (!o.msApprox.empty()) {
        job.march.octaves = parseOctaves(o.msApprox);
        job.march.transport = Transport::Octaves;
    }
    if (!o.transport.empty()) valueIn(kTransportNames, o.transport, job.march.transport);
    // `auto` is decided once the density is loaded (renderFrame, planTransport).
    if (job.march.transport == Transport::Octaves && job.march.octaves.count == 1)
        job.march.octaves.count = Octaves::kApproximation;
    if (job.march.transport != Transport::Octaves) job.march.octaves.count = 1;
    if (!o.environment.empty()) job.environment = parseEnvironment(o.environment);
    if (o.envSamples) job.environment.samples = *o.envSamples;
    if (!o.camera.empty())
        job.camera.projection =
            o.camera == "ortho" ? Projection::Orthographic : Projection::Perspective;
    if (!o.translate.empty()) job.camera.position = parseVec3(o.translate, "--translate");
    if (!o.lookat.empty()) job.camera.lookAt = parseVec3(o.lookat, "--lookat");
    if (!o.up.empty()) job.camera.up = parseVec3(o.up, "--up");
    if (o.fov) job.camera.fovDegrees = *o.fov;
    if (o.frame) job.camera.frameWidth = *o.frame;
    if (o.exposure) scene.exposure = *o.exposure;
}

namespace {

/// Whether the density grid's brick table (density/grid.h) pays for its build. On a device it
/// does (tree descents diverge), and in a render of passes. On the CPU where the render takes
/// more than 32 samples per leaf of the grid: a leaf's bricks take about as long to build as 30
/// samples save by reading them rather than the tree (docs/results/load.md). The work
/// estimate's bound settles it where it is below that, and a small grid's table (under 10 ms)
/// is built; else the samples are predicted from a pilot render of about 1024 pixels through
/// the tree (the bound overstated them 73 to 5700 times over five scenes).
bool brickTablePays(const RenderOptions& o, const Scene& scene)
{
    if (o.passes || o.timeLimit > 0.0) return true;
    if (o.backend == "cuda" || (o.backend == "auto" && probeCuda().available)) return true;
    constexpr double kSamplesPerLeaf = 32.0, kPilotLeaves = 8192.0, kPilotPixels = 1024.0;
    const double leaves = double(scene.grid->grid()->tree().nodeCount(0));
    if (scene.work.samples <= kSamplesPerLeaf * leaves) return false;
    if (leaves < kPilotLeaves) return true;
    RenderJob pilot = scene.job;
    const double pixels = double(pilot.width) * double(pilot.height);
    const int k = int(std::ceil(std::sqrt(pixels / kPilotPixels)));
    pilot.width = (pilot.width + k - 1) / k;
    pilot.height = (pilot.height + k - 1) / k;
    pilot.window = {};
    pilot.march.spp = 1;
    Image image;
    const RenderStats s = renderCpu(scene.density, pilot, image, {}, o.threads);
    const double predicted = double(s.densitySamples) * pixels /
                             (double(pilot.width) * double(pilot.height)) *
                             double(scene.job.march.spp);
    return predicted > kSamplesPerLeaf * leaves;
}

}  // namespace

std::vector<std::string> prepareScene(const RenderOptions& o, Scene& scene)
{
    try {
        applyOverrides(o, scene);
        if (o.transport == "auto") {
            const TransportPlan plan = planTransport(scene.density, scene.job);
            MarchSettings& m = scene.job.march;
            m.transport = plan.transport;
            // A path takes the plan's bounces unless --bounces gave them.
            m.bounces = plan.transport != Transport::Path ? 1
                        : o.bounces                       ? *o.bounces
                                                          : plan.bounces;
            m.octaves = plan.octaves;
            scene.transportWhy = plan.why;
            if (!o.quiet) std::fprintf(stderr, "vdbmarch: transport auto: %s\n", plan.why.c_str());
        }
        scene.job.stepLanes = o.stepLanes;
        settleRoulette(scene);
        validateJob(scene.job);
        if (!o.aov.empty()) {
            scene.layerRequest = parseLayers(o.aov);
            checkLayers(scene.layerRequest, scene.job);
        }
        scene.work = estimateWork(scene.density, scene.job);
        if (scene.grid && !scene.density.grid.bricks.cells && brickTablePays(o, scene)) {
            addBrickTable(*scene.grid);
            scene.density.grid.bricks = scene.grid->tables.bricks;
            scene.work = estimateWork(scene.density, scene.job);  // the device then holds bricks
        }
        return checkWork(scene.work, scene.job, o.force);
    } catch (const std::invalid_argument& e) {
        throw std::invalid_argument(o.input + ": " + e.what());
    }
}

void uploadAhead(const RenderOptions& o, Scene& scene)
{
    if (o.backend == "cpu" || scene.upload.scene) return;
    // No device: no free bytes (cudaMemory).
    if (cudaMemory().freeBytes < 2 * scene.work.deviceBytes) return;
    try {
        scene.upload = uploadCuda(scene.density, scene.job);
    } catch (const std::exception&) {
        // The render uploads the scene itself, and says what fails.
    }
}

RenderStats renderScene(const RenderOptions& o, Scene& scene, Image& image,
                        const ProgressFn& progress, const PassFn& passDone)
{
    bool cuda = o.backend == "cuda";
    if (o.backend != "cpu") {
        // A scene the device cannot hold is refused (cuda) or rendered on the CPU (auto) before
        // anything is uploaded.
        const CudaDevice dev = probeCuda();
        const CudaMemory memory = dev.available ? cudaMemory() : CudaMemory{};
        // An upload ahead (uploadAhead) holds its part of the estimate already.
        const std::string shortfall =
            memory.totalBytes > 0
                ? deviceMemoryShortfall(scene.work, memory.freeBytes + scene.upload.bytes)
                : std::string();
        if (cuda && !shortfall.empty())
            throw std::runtime_error(o.input + ": " + shortfall +
                                     ": render on the CPU (--backend cpu), or lower the "
                                     "resolution or the grid's resolution");
        if (o.backend == "auto") {
            cuda = dev.available && shortfall.empty();
            const std::string why = !dev.available ? dev.reason : shortfall;
            if (!o.quiet)
                std::fprintf(stderr, "vdbmarch: backend auto: %s\n",
                             cuda ? ("cuda (" + dev.name + ")").c_str() : ("cpu; " + why).c_str());
        }
    }
    // The flag's values are the strategies' names (checked by the command line).
    ShadowStrategy strategy = ShadowStrategy::Auto;
    valueIn(kShadowStrategyNames, o.shadowStrategy, strategy);
    try {
        const auto render = [&](const RenderJob& job, Image& out, const ProgressFn& report) {
            return cuda ? renderCuda(scene.density, job, out, strategy, report, &scene.upload)
                        : renderCpu(scene.density, job, out, report, o.threads);
        };
        RenderStats stats;
        if (!o.passes && !(o.timeLimit > 0.0)) {
            stats = render(scene.job, image, progress);
        } else {
            // The passes differ in their samples alone: one upload serves them all.
            if (cuda && !scene.upload.scene) scene.upload = uploadCuda(scene.density, scene.job);
            const PassFn done = [&](int passes, int total, double noise) {
                scene.passNoise = noise;
                if (passDone) passDone(passes, total, noise);
            };
            int taken = 0;
            stats = renderInPasses(
                scene.job, image, o.timeLimit,
                [&](const RenderJob& job, Image& one) { return render(job, one, {}); }, done,
                taken);
            scene.job.march.spp = taken;  // the stats say what was taken, the layers take it
        }
        scene.upload = {};  // the device's memory goes back before the layers and the write
        if (scene.layerRequest.any()) {
            // The layers' jobs light the scene in parts: with no upload left, each makes its own.
            const RenderPassFn layer = [&](const RenderJob& job, Image& out) {
                return render(job, out, {});
            };
            scene.layers = renderLayers(scene.layerRequest, scene, image, layer, o.threads, o.quiet,
                                        scene.layerSeconds);
        }
        return stats;
    } catch (const std::bad_alloc&) {
        // A frame the host cannot hold: say how large it is rather than "std::bad_alloc".
        const double bytes = double(4 * sizeof(float)) * scene.job.width * scene.job.height;
        const double gib = bytes / double(1u << 30);
        char what[160];
        std::snprintf(what, sizeof what,
                      ": out of host memory rendering %dx%d (its RGBA floats alone take "
                      "%.1f GiB)",
                      scene.job.width, scene.job.height, gib);
        throw std::runtime_error(o.input + what);
    }
}

std::string statsJson(const RenderStats& stats, const Scene& scene, const RunTimes& times)
{
    const RenderJob& job = scene.job;
    nlohmann::json j;
    j["backend"] = stats.backend;
    j["device"] = stats.device;
    j["resolution"] = {job.width, job.height};
    j["steps"] = job.march.steps;
    j["step_size"] = job.march.stepSize;
    j["shadow_steps"] = job.march.shadowSteps;
    j["lights"] = job.lights.size();
    // The terms the kernels were specialized with (dispatchInscatter, dispatchEmission).
    j["terms"] = nlohmann::json::array();
    if (job.sources() > 0) j["terms"].push_back("in-scattering");
    if (job.medium.emits()) {
        j["terms"].push_back("emission");
        j["emission"] = nameIn(kEmissionMapNames, job.emitter.map);
    }
    if (job.march.transport == Transport::Path && job.march.bounces > 1)
        j["terms"].push_back("multiple-scattering");
    if (job.environment.any()) {
        j["terms"].push_back("environment");
        j["environment"] = nameIn(kEnvironmentTypeNames, job.environment.type);
        j["environment_samples"] = job.environmentSamples();
    }
    if (job.march.transport == Transport::Octaves) {
        j["terms"].push_back("multiple-scattering-octaves");
        const Octaves& o = job.march.octaves;
        j["octaves"] = {{"count", o.count}, {"a", o.a}, {"b", o.b}, {"c", o.c}};
    }
    j["transport"] = transportName(job.march.transport);
    if (!scene.transportWhy.empty()) j["transport_auto"] = scene.transportWhy;
    j["bounces"] = job.march.bounces;
    j["spp"] = job.march.spp;
    if (scene.passNoise >= 0.0) j["relative_noise"] = scene.passNoise;
    j["estimator"] =
        job.march.transport == Transport::Path ? "path" : estimatorName(job.march.estimator);
    if (job.march.estimator == Estimator::Adaptive) j["step_depth"] = job.march.stepDepth;
    j["attenuation"] = isTracking(job.march.estimator) || job.march.transport == Transport::Path
                           ? "none"
                           : attenuationName(job.march.attenuation);
    j["jitter"] = job.march.jitter;
    j["cutoff"] = job.march.cutoff;
    j["roulette"] = job.march.roulette;
    j["shadow_roulette"] = job.march.shadowRoulette;
    j["density_samples"] = stats.densitySamples;
    j["shadow_samples"] = stats.shadowSamples;
    j["seconds"] = stats.seconds;
    j["setup_seconds"] = stats.setupSeconds;
    if (stats.backend == "cuda") {
        j["kernel_seconds"] = stats.kernelSeconds;
        j["copy_seconds"] = stats.copySeconds;
        j["device_bytes"] = stats.deviceBytes;
        j["upload_seconds"] = stats.uploadSeconds;
        j["uploaded_ahead"] = stats.uploadedAhead;
    }
    j["samples_per_second"] =
        stats.seconds > 0 ? double(stats.densitySamples) / stats.seconds : 0.0;
    j["load_seconds"] = times.load;
    j["write_seconds"] = times.write;
    if (!scene.layers.empty()) {
        j["layers"] = nlohmann::json::array();
        for (const ExrChannel& c : scene.layers) j["layers"].push_back(c.name);
        j["layer_seconds"] = scene.layerSeconds;
    }
    if (scene.grid) {
        const LoadPhases& p = scene.grid->phases;
        j["load"] = {{"validate_seconds", p.validate}, {"read_seconds", p.read},
                     {"sanitize_seconds", p.sanitize}, {"convert_seconds", p.convert},
                     {"tables_seconds", p.tables},     {"file_bytes", p.fileBytes},
                     {"grid_bytes", p.gridBytes},      {"majorant_bytes", p.majorantBytes},
                     {"brick_bytes", p.brickBytes}};
    }
    j["peak_host_bytes"] = peakHostBytes();
    return j.dump(2) + "\n";
}

}  // namespace vdbm
