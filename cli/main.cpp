// vdbmarch: the command line. The only place that knows about files, terminals and exit codes.
#include "cli/image_io.h"
#include "cli/progress.h"
#include "cli/scene.h"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <iostream>
#include <optional>
#include <sstream>

namespace {

using namespace vdbm;

struct RenderOptions {
    std::string input, output, png, statsJson;
    std::string resolution, attenuation, camera, translate, lookat, up;
    std::optional<int> steps, shadowSteps, spp, seed;
    std::optional<float> fov, frame, exposure, cutoff;
    bool jitter = false, quiet = false;
    int threads = 0;
};

Vec3 parseVec3(const std::string& text, const char* flag)
{
    Vec3 v;
    char c1 = 0, c2 = 0;
    std::istringstream in(text);
    if (!(in >> v.x >> c1 >> v.y >> c2 >> v.z) || c1 != ',' || c2 != ',' || !in.eof())
        throw std::invalid_argument(std::string(flag) + ": expected X,Y,Z, got '" + text + "'");
    return v;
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
    if (o.steps) job.march.steps = *o.steps, job.march.stepSize = 0.0f;
    if (o.shadowSteps) job.march.shadowSteps = *o.shadowSteps, job.march.shadowStepSize = 0.0f;
    if (o.spp) job.march.spp = *o.spp;
    if (o.seed) job.march.seed = uint32_t(*o.seed);
    if (o.cutoff) job.march.cutoff = *o.cutoff;
    if (o.jitter) job.march.jitter = true;
    if (!o.attenuation.empty()) job.march.attenuation = attenuationFromName(o.attenuation);
    if (!o.camera.empty())
        job.camera.projection =
            o.camera == "ortho" ? Projection::Orthographic : Projection::Perspective;
    if (!o.translate.empty()) job.camera.position = parseVec3(o.translate, "--translate");
    if (!o.lookat.empty()) job.camera.lookAt = parseVec3(o.lookat, "--lookat");
    if (!o.up.empty()) job.camera.up = parseVec3(o.up, "--up");
    if (o.fov) job.camera.fovDegrees = *o.fov;
    if (o.frame) job.camera.frameWidth = *o.frame;
    if (o.exposure) scene.exposure = *o.exposure;
    const Vec3 forward = job.camera.lookAt - job.camera.position;
    if (length(forward) == 0.0f)
        throw std::invalid_argument("camera position and lookat must differ");
    if (length(cross(normalize(forward), job.camera.up)) < 1e-6f)
        throw std::invalid_argument("camera up must not be parallel to the view direction");
}

std::string statsJson(const RenderStats& stats, const Scene& scene)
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
    j["spp"] = job.march.spp;
    j["attenuation"] = attenuationName(job.march.attenuation);
    j["jitter"] = job.march.jitter;
    j["density_samples"] = stats.densitySamples;
    j["seconds"] = stats.seconds;
    j["samples_per_second"] =
        stats.seconds > 0 ? double(stats.densitySamples) / stats.seconds : 0.0;
    return j.dump(2) + "\n";
}

int runRender(const RenderOptions& o)
{
    Scene scene = loadScene(o.input);
    try {
        applyOverrides(o, scene);
        validateJob(scene.job);
    } catch (const std::invalid_argument& e) {
        throw std::invalid_argument(o.input + ": " + e.what());
    }
    if (!o.png.empty() && !pngSupported())
        throw ImageError(o.png + ": this build has no PNG support");
    Image image;
    RenderStats stats;
    {
        ProgressBar bar("rendering", !o.quiet);
        stats = renderCpu(
            scene.density, scene.job, image, [&](double f) { bar.update(f); }, o.threads);
    }
    writeExr(o.output, image);
    if (!o.png.empty()) writePng(o.png, image, scene.exposure);
    if (!o.statsJson.empty()) writeTextFile(o.statsJson, statsJson(stats, scene));
    if (!o.quiet) {
        std::fprintf(stderr, "vdbmarch: %s (%dx%d, %s, %s) in %.3f s, %.1f M samples/s\n",
                     o.output.c_str(), image.width, image.height, stats.backend.c_str(),
                     stats.device.c_str(), stats.seconds,
                     stats.seconds > 0 ? 1e-6 * double(stats.densitySamples) / stats.seconds : 0.0);
        if (!o.png.empty()) std::fprintf(stderr, "vdbmarch: preview %s\n", o.png.c_str());
    }
    return 0;
}

}  // namespace

int main(int argc, char** argv)
{
    CLI::App app{"vdbmarch: volumetric ray marching of VDB grids and procedural media"};
    app.require_subcommand(0, 1);
    bool version = false;
    app.add_flag("--version", version, "print the version and exit");

    RenderOptions ro;
    CLI::App* render = app.add_subcommand("render", "render a scene to EXR");
    render->add_option("scene", ro.input, "scene file (.json)")->required();
    render
        ->add_option("-o,--output", ro.output, "output EXR (RGBA float, alpha = 1 - transmittance)")
        ->required();
    render->add_option("--png", ro.png, "also write an sRGB PNG preview");
    render->add_option("--res", ro.resolution, "resolution WxH");
    render->add_option("--steps", ro.steps, "primary steps per ray segment")
        ->check(CLI::Range(1, 100000000));
    render->add_option("--shadow-steps", ro.shadowSteps, "steps per shadow ray (0: no shadows)")
        ->check(CLI::Range(0, 100000000));
    render->add_option("--attenuation", ro.attenuation, "incremental | powf | pow | optical-depth")
        ->check(CLI::IsMember({"incremental", "powf", "pow", "optical-depth"}));
    render->add_option("--spp", ro.spp, "samples per pixel")->check(CLI::Range(1, 65536));
    render->add_option("--seed", ro.seed, "seed of the jitter hash")->check(CLI::Range(0, 1 << 30));
    render->add_flag("--jitter", ro.jitter, "jittered sample positions instead of midpoints");
    render
        ->add_option("--cutoff", ro.cutoff,
                     "stop rays whose transmittance falls below this (biased; 0: off)")
        ->check(CLI::Range(0.0, 0.999));
    render->add_option("--threads", ro.threads, "CPU threads (0: all cores)")
        ->check(CLI::Range(0, 4096));
    render->add_option("--camera", ro.camera, "persp | ortho")
        ->check(CLI::IsMember({"persp", "ortho"}));
    render->add_option("--translate", ro.translate, "camera position X,Y,Z");
    render->add_option("--lookat", ro.lookat, "camera target X,Y,Z");
    render->add_option("--up", ro.up, "camera up vector X,Y,Z");
    render->add_option("--fov", ro.fov, "horizontal field of view in degrees")
        ->check(CLI::Range(0.01, 179.0));
    render->add_option("--frame", ro.frame, "orthographic frame width")->check(CLI::PositiveNumber);
    render->add_option("--exposure", ro.exposure, "PNG preview exposure in stops")
        ->check(CLI::Range(-50.0, 50.0));
    render->add_option("--stats-json", ro.statsJson, "write run statistics as JSON");
    render->add_flag("-q,--quiet", ro.quiet, "print nothing but errors");

    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return app.exit(e);
    }
    if (version) {
        std::printf("vdbmarch %s\n", VDBMARCH_VERSION);
        return 0;
    }
    try {
        if (*render) return runRender(ro);
        std::cout << app.help();
        return 2;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "vdbmarch: %s\n", e.what());
        return 1;
    }
}
