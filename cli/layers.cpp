#include "cli/layers.h"

#include "march/depth.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>

namespace vdbm {

LayerRequest parseLayers(const std::string& list)
{
    LayerRequest r;
    std::stringstream in(list);
    std::string name;
    int named = 0;
    while (std::getline(in, name, ',')) {
        ++named;
        if (name == "T")
            r.transmittance = true;
        else if (name == "depth")
            r.depth = true;
        else if (name == "lights")
            r.lights = true;
        else if (name == "direct")
            r.direct = true;
        else if (name == "indirect")
            r.indirect = true;
        else if (name == "albedo")
            r.albedo = true;
        else if (name == "all")
            r = {true, true, true, true, true, true, true};
        else
            throw std::invalid_argument("--aov: unknown layer '" + name +
                                        "' (T, depth, lights, direct, indirect, albedo or all)");
    }
    if (named == 0 || list.back() == ',')
        throw std::invalid_argument("--aov: expected layer names separated by commas");
    return r;
}

void checkLayers(LayerRequest& request, const RenderJob& job)
{
    const bool paths = job.march.transport == Transport::Path && job.march.bounces > 1;
    if (paths || !(request.direct || request.indirect)) return;
    if (request.all) {
        request.direct = request.indirect = false;
        return;
    }
    throw std::invalid_argument(std::string("--aov ") + (request.direct ? "direct" : "indirect") +
                                ": light scattered once and the rest are layers of the path "
                                "transport with 2 or more bounces (--transport path --bounces N)");
}

namespace {

/// prefix.R, prefix.G, prefix.B from an image's RGB.
void addRgb(std::vector<ExrChannel>& out, const std::string& prefix, const Image& image)
{
    const size_t n = size_t(image.width) * image.height;
    for (int c = 0; c < 3; ++c) {
        ExrChannel ch{prefix + "." + "RGB"[c], std::vector<float>(n)};
        for (size_t p = 0; p < n; ++p) ch.values[p] = image.rgba[p * 4 + c];
        out.push_back(std::move(ch));
    }
}

/// The job lit by light `keep` alone (-1: none), with or without its environment and emission.
/// The other lights keep their places at intensity 0, so that each light's shadow rays keep
/// their sample keys (a light's index is part of them).
RenderJob litBy(const RenderJob& job, int keep, bool environment, bool emission)
{
    RenderJob j = job;
    for (size_t i = 0; i < j.lights.size(); ++i)
        if (int(i) != keep) j.lights[i].intensity = 0.0f;
    if (!environment) j.environment = EnvironmentSpec{};
    if (!emission) j.medium.emission = Vec3(0.0f);
    return j;
}

}  // namespace

std::vector<ExrChannel> renderLayers(const LayerRequest& request, const Scene& scene,
                                     const Image& beauty, const LayerRenderFn& render, int threads,
                                     bool quiet, double& seconds)
{
    const auto start = std::chrono::steady_clock::now();
    const RenderJob& job = scene.job;
    std::vector<ExrChannel> out;
    Image image;
    const auto layer = [&](const std::string& name, const RenderJob& j) {
        if (!quiet) std::fprintf(stderr, "vdbmarch: layer %s\n", name.c_str());
        render(j, image);
        return image;
    };
    if (request.transmittance || request.albedo) {
        // No light but a constant sky of radiance 1 behind the medium: the radiance is T.
        RenderJob t = job;
        t.lights.clear();
        t.medium.emission = Vec3(0.0f);
        t.environment = constantEnvironment(Vec3(1.0f));
        t.environment.samples = 0;
        if (t.march.transport == Transport::Path) t.march.estimator = Estimator::Ratio;
        t.march.transport = Transport::Single;
        t.march.bounces = 1;
        const Image T = layer("T", t);
        if (request.transmittance) addRgb(out, "T", T);
        if (request.albedo) {
            Image albedo = T;
            const Vec3 a = job.medium.albedo();
            for (size_t p = 0; p < albedo.rgba.size(); p += 4)
                for (int c = 0; c < 3; ++c) albedo.rgba[p + c] = a[c] * (1.0f - T.rgba[p + c]);
            addRgb(out, "albedo", albedo);
        }
    }
    if (request.depth) {
        if (!quiet) std::fprintf(stderr, "vdbmarch: layer depth (CPU)\n");
        DepthLayers d = renderDepthCpu(scene.density, job, threads);
        out.push_back({"depth.Z", std::move(d.z)});
        out.push_back({"depth.mean", std::move(d.mean)});
    }
    if (request.lights) {
        for (size_t i = 0; i < job.lights.size(); ++i) {
            const std::string name =
                "light." +
                (i < scene.lightNames.size() ? scene.lightNames[i] : "light" + std::to_string(i));
            addRgb(out, name, layer(name, litBy(job, int(i), false, false)));
        }
        if (job.environment.any())
            addRgb(out, "environment", layer("environment", litBy(job, -1, true, false)));
        if (job.medium.emits())
            addRgb(out, "emission", layer("emission", litBy(job, -1, false, true)));
    }
    if (request.direct || request.indirect) {
        RenderJob once = job;
        once.march.bounces = 1;
        const Image direct = layer("direct", once);
        if (request.direct) addRgb(out, "direct", direct);
        if (request.indirect) {
            Image rest = beauty;
            for (size_t p = 0; p < rest.rgba.size(); ++p) rest.rgba[p] -= direct.rgba[p];
            addRgb(out, "indirect", rest);
        }
    }
    seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return out;
}

ExrMetadata renderMetadata(const Scene& scene, const RenderStats& stats)
{
    const RenderJob& job = scene.job;
    const CameraFrame f = CameraFrame::make(job.camera, job.width, job.height);
    ExrMetadata m{};
    // Row vectors, as Imath's M44f: p_camera = p_world * worldToCamera.
    const Vec3 back = f.forward * -1.0f;
    const Vec3 axes[3] = {f.right, f.up, back};
    for (int col = 0; col < 3; ++col) {
        for (int row = 0; row < 3; ++row) m.worldToCamera[row][col] = axes[col][row];
        m.worldToCamera[3][col] = -dot(f.origin, axes[col]);
        m.worldToCamera[col][3] = 0.0f;
    }
    m.worldToCamera[3][3] = 1.0f;
    // Camera to NDC: perspective x / (-z tan(fov/2)), y likewise by the frame's aspect, z the
    // reciprocal depth; orthographic x and y over the frame's half extents, z the depth.
    float project[4][4] = {};
    project[0][0] = 1.0f / f.halfWidth;
    project[1][1] = 1.0f / f.halfHeight;
    if (f.projection == Projection::Perspective) {
        project[2][3] = -1.0f;  // w = -z
        project[3][2] = 1.0f;   // z_ndc = 1 / -z
    } else {
        project[2][2] = -1.0f;
        project[3][3] = 1.0f;
    }
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) {
            float v = 0.0f;
            for (int k = 0; k < 4; ++k) v += m.worldToCamera[r][k] * project[k][c];
            m.worldToNDC[r][c] = v;
        }
    const MarchSettings& s = job.march;
    const auto add = [&](const char* key, const std::string& value) {
        m.strings.push_back({std::string("vdbmarch/") + key, value});
    };
    add("transport", transportName(s.transport));
    if (s.transport != Transport::Path) {
        add("estimator", estimatorName(s.estimator));
        add("attenuation", attenuationName(s.attenuation));
        add("steps", std::to_string(s.steps));
        add("shadowSteps", std::to_string(s.shadowSteps));
    } else {
        add("bounces", std::to_string(s.bounces));
    }
    add("spp", std::to_string(s.spp));
    add("seed", std::to_string(s.seed));
    add("backend", stats.backend);
    add("device", stats.device);
    std::string lights;
    for (size_t i = 0; i < scene.lightNames.size(); ++i)
        lights += (i ? "," : "") + scene.lightNames[i];
    add("lights", lights);
    char seconds[32];
    std::snprintf(seconds, sizeof seconds, "%.6f", stats.seconds);
    add("renderSeconds", seconds);
    return m;
}

}  // namespace vdbm
