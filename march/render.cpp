// What both backends share: the job's checks, the CUDA backend's plan (so that the CPU build,
// the tests and the benchmark read the same decision) and the flat scene view.
#include "march/render.h"

#include "core/blackbody.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <string>
#include <utility>

namespace vdbm {

EmitterSpec fieldEmitter(EmissionSource source)
{
    EmitterSpec e;
    e.map = EmissionMap::Field;
    e.source = std::move(source);
    return e;
}

EmitterSpec temperatureEmitter(EmissionSource source, float scale, float offset)
{
    if (!(scale > 0.0f && scale < 1e12f))
        throw std::invalid_argument("temperature scale must be > 0");
    EmitterSpec e;
    e.map = EmissionMap::Temperature;
    e.scale = scale;
    e.offset = offset;
    e.hottest = offset + scale * source.largest();
    e.source = std::move(source);
    // A blackbody's luminance at 500 K is 2e-10 of its luminance at 1000 K: nothing shows.
    if (!(e.hottest >= 500.0f && e.hottest <= 1e5f)) {
        char why[160];
        std::snprintf(why, sizeof why,
                      "the temperature field's hottest point (offset + scale * its largest "
                      "value) must be between 500 and 100000 K (it is %g K)",
                      double(e.hottest));
        throw std::invalid_argument(why);
    }
    constexpr int kEntries = 256;  // within 0.15% of Planck where it shows (Blackbody tests)
    e.blackbody = blackbodyTable(e.hottest, kEntries);
    return e;
}

EnvironmentSpec constantEnvironment(Vec3 color)
{
    EnvironmentSpec e;
    e.type = maxComponent(color) > 0.0f ? EnvironmentType::Constant : EnvironmentType::None;
    e.color = color;
    return e;
}

EnvironmentSpec gradientEnvironment(Vec3 zenith, Vec3 horizon)
{
    EnvironmentSpec e;
    e.type = EnvironmentType::Gradient;
    e.color = zenith;
    e.horizon = horizon;
    return e;
}

EnvironmentSpec mapEnvironment(std::vector<Vec3> texels, int width, int height, float intensity,
                               float rotationDegrees)
{
    char why[200];
    if (!(width >= 2 && height >= 1 && width == 2 * height &&
          texels.size() == size_t(width) * size_t(height))) {
        std::snprintf(why, sizeof why,
                      "a lat-long environment map is twice as wide as it is high (this one is "
                      "%dx%d)",
                      width, height);
        throw std::invalid_argument(why);
    }
    if (!(intensity >= 0.0f && intensity < 1e30f))
        throw std::invalid_argument("the environment's intensity must be >= 0 and finite");
    if (!(std::fabs(rotationDegrees) <= 1e6f))
        throw std::invalid_argument("the environment's rotation must be finite");
    EnvironmentSpec e;
    e.type = EnvironmentType::Map;
    e.width = width;
    e.height = height;
    e.rotationDegrees = rotationDegrees;
    // The cells' weights: their luminance, times the intensity, under the [1 6 1] / 8 filter
    // in each direction (what the bilinear radiance averages to over a cell; wrapping in
    // longitude, clamped at the poles), so that a bright texel's light spread into its
    // neighbours is sampled there too.
    std::vector<double> lum(texels.size());
    for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x) {
            Vec3& t = texels[size_t(y) * size_t(width) + size_t(x)];
            if (!(minComponent(t) >= 0.0f && maxComponent(t) < 1e30f)) {
                std::snprintf(why, sizeof why,
                              "environment map texel (%d, %d) is negative or not finite", x, y);
                throw std::invalid_argument(why);
            }
            t = t * intensity;
            lum[size_t(y) * size_t(width) + size_t(x)] = double(luminance(t));
        }
    const double tap[3] = {1.0 / 8.0, 6.0 / 8.0, 1.0 / 8.0};
    const auto weight = [&](int x, int y) {
        double sum = 0.0;
        for (int dy = -1; dy <= 1; ++dy) {
            const int yy = std::min(std::max(y + dy, 0), height - 1);
            for (int dx = -1; dx <= 1; ++dx) {
                const int xx = (x + dx + width) % width;
                sum += tap[dy + 1] * tap[dx + 1] * lum[size_t(yy) * size_t(width) + size_t(xx)];
            }
        }
        return sum;
    };
    e.rowCdf.assign(size_t(height) + 1, 0.0f);
    e.columnCdf.assign(size_t(height) * size_t(width + 1), 0.0f);
    double total = 0.0;
    std::vector<double> row(size_t(width) + 1);
    for (int y = 0; y < height; ++y) {
        const double sinTheta = std::sin(double(kPi) * (y + 0.5) / height);
        row[0] = 0.0;
        for (int x = 0; x < width; ++x)
            row[size_t(x) + 1] = row[size_t(x)] + weight(x, y) * sinTheta;
        float* cdf = e.columnCdf.data() + size_t(y) * size_t(width + 1);
        for (int x = 0; x <= width; ++x)
            cdf[x] = row[width] > 0.0 ? float(row[size_t(x)] / row[size_t(width)])
                                      : float(x) / float(width);
        cdf[width] = 1.0f;
        total += row[size_t(width)];
        e.rowCdf[size_t(y) + 1] = float(total);  // normalized below
    }
    if (!(total > 0.0)) return EnvironmentSpec{};  // black: no environment
    for (int y = 1; y <= height; ++y) e.rowCdf[size_t(y)] = float(e.rowCdf[size_t(y)] / total);
    e.rowCdf[size_t(height)] = 1.0f;
    e.texels = std::move(texels);
    return e;
}

void validateJob(const RenderJob& job)
{
    auto fail = [](const std::string& what) { throw std::invalid_argument(what); };
    if (job.width <= 0 || job.height <= 0 || job.width > 65536 || job.height > 65536)
        fail("resolution must be between 1x1 and 65536x65536");
    const PixelWindow& w = job.window;
    if (w.width != 0 && !(w.x >= 0 && w.y >= 0 && w.width > 0 && w.height > 0 &&
                          w.width <= job.width - w.x && w.height <= job.height - w.y))
        fail("the window must lie inside the frame");
    const MarchSettings& m = job.march;
    if (m.stepSize <= 0.0f && (m.steps < 1 || m.steps > 100000000))
        fail("steps must be between 1 and 1e8");
    if (m.shadowSteps < 0 || m.shadowSteps > 100000000)
        fail("shadow steps must be between 0 and 1e8");
    if (!(m.stepSize >= 0.0f) || !(m.shadowStepSize >= 0.0f)) fail("step sizes must be >= 0");
    if (m.spp < 1 || m.spp > 65536) fail("samples per pixel must be between 1 and 65536");
    if (m.firstSample < 0 || m.pixelSamples < 0) fail("sample indices must be >= 0");
    if (!(m.cutoff >= 0.0f && m.cutoff < 1.0f)) fail("cutoff must be in [0, 1)");
    if (!(m.roulette >= 0.0f && m.roulette < 1.0f)) fail("roulette must be in [0, 1)");
    if (!(m.shadowRoulette >= 0.0f && m.shadowRoulette < 1.0f))
        fail("shadow roulette must be in [0, 1)");
    if (!(m.minDensity >= 0.0f && m.minDensity < 1e30f))
        fail("min density must be >= 0 and finite");
    if (!(job.medium.g > -1.0f && job.medium.g < 1.0f)) fail("medium g must be in (-1, 1)");
    if (m.estimator == Estimator::Adaptive && !(m.stepDepth >= 1e-6f && m.stepDepth <= 100.0f))
        fail("step depth (adaptive estimator) must be between 1e-6 and 100");
    if (isTracking(m.estimator)) {
        const char* name = estimatorName(m.estimator);
        if (m.cutoff > 0.0f)
            fail(std::string(name) + " tracking is unbiased: it takes no cutoff (set cutoff 0)");
        if (m.roulette > 0.0f || m.shadowRoulette > 0.0f)
            fail(std::string(name) +
                 " tracking plays its own roulette: set roulette and shadow_roulette 0");
        if (m.minDensity > 0.0f)
            fail(std::string(name) + " tracking is unbiased: it takes no min density (set 0)");
    }
    if (m.estimator == Estimator::Delta) {
        const Vec3 t = job.medium.sigmaT();
        if (!(t.x == t.y && t.y == t.z))
            fail("delta tracking needs a grey medium (equal sigma_t in R, G, B); use ratio");
    }
    const Vec3 forward = job.camera.lookAt - job.camera.position;
    if (length(forward) == 0.0f) fail("camera position and lookat must differ");
    if (length(cross(normalize(forward), job.camera.up)) < 1e-6f)
        fail("camera up must not be parallel to the view direction");
    if (minComponent(job.medium.sigmaA) < 0.0f || minComponent(job.medium.sigmaS) < 0.0f)
        fail("sigma_a and sigma_s must be >= 0");
    if (job.emitter.map == EmissionMap::Temperature &&
        (job.emitter.blackbody.size() < 2 || !(job.emitter.hottest > 0.0f)))
        fail("a temperature emitter needs its blackbody table (temperatureEmitter)");
    if (m.transport == Transport::Path) {
        if (m.bounces < 1 || m.bounces > 1000000) fail("bounces must be between 1 and 1e6");
        if (m.estimator != Estimator::March)
            fail(
                "the path transport tracks its own flights (delta) and shadow rays (ratio): "
                "--estimator applies to the single transport");
        if (m.cutoff > 0.0f || m.roulette > 0.0f || m.shadowRoulette > 0.0f || m.minDensity > 0.0f)
            fail(
                "the path transport is unbiased: it takes no cutoff, roulette, shadow roulette "
                "or min density");
    } else if (m.bounces != 1) {
        fail(std::string("the ") + transportName(m.transport) + " transport scatters once: " +
             std::to_string(m.bounces) + " bounces need the path transport");
    }
    const Octaves& o = m.octaves;
    if (m.transport == Transport::Octaves) {
        if (o.count < 2 || o.count > 64) fail("octaves must be between 2 and 64");
        if (!(o.a > 0.0f && o.a <= 1.0f && o.b > 0.0f && o.b <= 1.0f && o.c >= 0.0f && o.c <= 1.0f))
            fail("octaves: a and b must be in (0, 1], c in [0, 1]");
        if (isTracking(m.estimator))
            fail(
                "the octaves' transport raises marched shadow transmittances to powers: it takes "
                "the march or adaptive estimator");
    } else if (o.count != 1) {
        fail("octaves need the octaves transport");
    }
    const EnvironmentSpec& env = job.environment;
    const Vec3 envLow = vmin(env.color, env.horizon), envHigh = vmax(env.color, env.horizon);
    if (!(minComponent(envLow) >= 0.0f && maxComponent(envHigh) < 1e30f))
        fail("the environment's radiance must be >= 0 and finite");
    // 0: the environment is seen behind the medium and by escaping paths, sampled nowhere.
    if (env.any() && (env.samples < 0 || env.samples > 1024))
        fail("environment samples must be between 0 and 1024");
    if (env.type == EnvironmentType::Map &&
        (env.texels.size() != size_t(env.width) * size_t(env.height) ||
         env.rowCdf.size() != size_t(env.height) + 1 ||
         env.columnCdf.size() != size_t(env.height) * size_t(env.width + 1)))
        fail("an environment map needs its texels and tables (mapEnvironment)");
    if (job.stepLanes != 4 && job.stepLanes != 8)
        fail("step lanes (per-step shadow strategy) must be 4 or 8");
}

namespace {

/// Why the per-step (or per-light) strategy cannot run the job (planShadows: not `march`).
const char* fallbackWhy(bool perStep, const RenderJob& job)
{
    if (job.march.transport == Transport::Path)
        return perStep ? "per-step is built for single scattering"
                       : "per-light is built for single scattering";
    if (job.medium.emits())
        return perStep ? "per-step is built for media that do not emit"
                       : "per-light is built for media that do not emit";
    return perStep ? "per-step is built for the march estimator only"
                   : "per-light is built for the march estimator only";
}

}  // namespace

ShadowPlan planShadows(const DensitySpec& density, const RenderJob& job, ShadowStrategy asked,
                       int multiprocessors)
{
    const int lights = job.sources();
    const MarchSettings& m = job.march;
    // Lanes are built for the march estimator of single scattering in a medium that does not
    // emit.
    const bool march =
        m.estimator == Estimator::March && m.transport == Transport::Single && !job.medium.emits();
    // Auto's arms, measured on an H100 (docs/design.md, "Decisions"): only where the pixels
    // leave the device idle. The frame's, not a window's: every window of a frame takes the
    // plan (and so the pixels) the whole frame would.
    const bool small = size_t(job.width) * size_t(job.height) <=
                       size_t(2048) * size_t(std::max(1, multiprocessors));
    const bool autoPerStep = asked == ShadowStrategy::Auto && small && march && lights > 0 &&
                             density.hasGrid && m.stepSize <= 0.0f && m.steps >= 1000 &&
                             m.shadowStepSize <= 0.0f && m.shadowSteps >= 100;
    const bool autoPerLight =
        asked == ShadowStrategy::Auto && small && march && lights >= 4 && !autoPerStep;
    ShadowPlan plan;
    if (asked == ShadowStrategy::PerLight || autoPerLight) {
        if (march) {
            plan.strategy = ShadowStrategy::PerLight;
            plan.lanes = perLightLanes(lights);
        } else {
            plan.fallback = fallbackWhy(false, job);
        }
    } else if ((asked == ShadowStrategy::PerStep && lights > 0) || autoPerStep) {
        if (march) {
            plan.strategy = ShadowStrategy::PerStep;
            plan.lanes = job.stepLanes;
        } else {
            plan.fallback = fallbackWhy(true, job);
        }
    }
    return plan;
}

SceneView makeSceneView(const RenderJob& job, const Light* lights)
{
    SceneView s;
    s.camera = CameraFrame::make(job.camera, job.width, job.height);
    s.medium = job.medium;
    const EmitterSpec& e = job.emitter;
    s.emitter = Emitter{e.map,
                        &e.source.field,
                        e.source.hasGrid ? &e.source.grid : nullptr,
                        e.scale,
                        e.offset,
                        e.blackbody.data(),
                        int(e.blackbody.size()),
                        e.hottest};
    s.march = job.march;
    s.lights = lights;
    s.lightCount = int(job.lights.size());
    const EnvironmentSpec& env = job.environment;
    Environment& sky = s.environment;
    sky.type = env.type;
    sky.color = env.color;
    sky.horizon = env.horizon;
    const float rotation = env.rotationDegrees * kPi / 180.0f;
    sky.cosRotation = std::cos(rotation);
    sky.sinRotation = std::sin(rotation);
    sky.map = EnvironmentMap{env.texels.data(), env.rowCdf.data(), env.columnCdf.data(), env.width,
                             env.height};
    sky.samples = job.environmentSamples();
    sky.withEscapes = job.march.transport == Transport::Path && sky.samples > 0;
    s.width = job.width;
    s.height = job.height;
    const PixelWindow w = job.region();
    s.windowX = w.x;
    s.windowY = w.y;
    s.windowWidth = w.width;
    s.windowHeight = w.height;
    return s;
}

void copyWithAllCores(float* dst, const float* src, size_t count)
{
    constexpr size_t kPiece = size_t(1) << 16;  // floats a task: 256 KiB
    tbb::parallel_for(
        tbb::blocked_range<size_t>(0, count, kPiece), [&](const tbb::blocked_range<size_t>& r) {
            std::memcpy(dst + r.begin(), src + r.begin(), (r.end() - r.begin()) * sizeof(float));
        });
}

}  // namespace vdbm
