#include "cli/work_estimate.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace vdbm {

WorkEstimate estimateWork(const DensitySpec& density, const RenderJob& job)
{
    const MarchSettings& m = job.march;
    WorkEstimate w;
    w.frameBytes = uint64_t(job.width) * uint64_t(job.height) * 4 * sizeof(float);
    const Bounds box = dispatchField(density, [](const auto& f) { return f.bounds(); });
    const double diagonal = box.empty() ? 0.0 : double(length(box.hi - box.lo));
    const double maxDensity =
        double(dispatchField(density, [](const auto& f) { return f.maxDensity(); }));
    const double depth = double(maxComponent(job.medium.sigmaT())) * maxDensity * diagonal;
    const auto steps = [&](int count, float stepSize) {
        switch (m.estimator) {
            case Estimator::March:
                return stepSize > 0.0f ? std::max(1.0, std::ceil(diagonal / double(stepSize)))
                                       : double(count);
            case Estimator::Adaptive:
                return std::ceil(depth / double(m.stepDepth)) + 1.0;
            default:
                return std::ceil(depth) + 1.0;
        }
    };
    if (m.transport == Transport::Path) {
        // Flights of about depth + 1 collisions each; a diffusing path scatters about depth^2
        // times before it leaves (fewer where it is absorbed), at most `bounces` times.
        const double events = std::min(double(m.bounces), 1.0 + depth * depth);
        w.samplesPerRay = (events + 1.0) * (std::ceil(depth) + 1.0);
        w.shadowSamplesPerStep = m.marchesShadowRays() ? double(job.sources()) : 0.0;
    } else {
        w.samplesPerRay = steps(m.steps, m.stepSize);
        w.shadowSamplesPerStep =
            m.marchesShadowRays() ? double(job.sources()) * steps(m.shadowSteps, m.shadowStepSize)
                                  : 0.0;
    }
    w.samples = double(job.width) * double(job.height) * double(m.spp) * w.samplesPerRay *
                (1.0 + w.shadowSamplesPerStep);
    const EmitterSpec& e = job.emitter;
    w.deviceGridBytes =
        (density.hasGrid ? deviceBytes(density.grid) : 0) +
        (e.map != EmissionMap::Uniform && e.source.hasGrid ? deviceBytes(e.source.grid) : 0);
    const EnvironmentSpec& env = job.environment;
    w.deviceBytes = w.deviceGridBytes + w.frameBytes + env.texels.size() * sizeof(env.texels[0]) +
                    (env.rowCdf.size() + env.columnCdf.size()) * sizeof(float);
    return w;
}

std::vector<std::string> checkWork(const WorkEstimate& work, const RenderJob& job, bool force)
{
    char what[320];
    std::vector<std::string> warnings;
    const double gib = double(work.frameBytes) / double(1u << 30);
    if (work.frameBytes > kMaxFrameBytes && !force) {
        std::snprintf(what, sizeof what,
                      "a %dx%d frame takes %.1f GiB of RGBA floats (over %.0f GiB): lower the "
                      "resolution, or pass --force",
                      job.width, job.height, gib, double(kMaxFrameBytes >> 30));
        throw std::invalid_argument(what);
    }
    if (work.frameBytes > kLargeFrameBytes) {
        std::snprintf(what, sizeof what, "the %dx%d frame takes %.1f GiB", job.width, job.height,
                      gib);
        warnings.push_back(what);
    }
    std::snprintf(what, sizeof what,
                  "up to %.2g density samples (%dx%d pixels x %d spp x %.3g steps x (1 + %.3g "
                  "shadow samples per step))",
                  work.samples, job.width, job.height, job.march.spp, work.samplesPerRay,
                  work.shadowSamplesPerStep);
    if (!(work.samples <= kMaxSamples) && !force) {
        char limit[32];
        std::snprintf(limit, sizeof limit, "%.0e", kMaxSamples);
        throw std::invalid_argument(std::string(what) + ", over the limit of " + limit +
                                    ": lower the resolution, spp, steps, shadow steps or lights, "
                                    "or pass --force");
    }
    if (work.samples > kLargeSamples)
        warnings.push_back(std::string(what) + ": this may take long");
    return warnings;
}

std::string deviceMemoryShortfall(const WorkEstimate& work, uint64_t freeBytes)
{
    if (work.deviceBytes <= freeBytes) return {};
    const auto gib = [](uint64_t bytes) { return double(bytes) / double(1u << 30); };
    char what[240];
    std::snprintf(what, sizeof what,
                  "the render needs %.2f GiB of device memory (grids and their tables %.2f GiB, "
                  "the frame %.2f GiB) and the device has %.2f GiB free",
                  gib(work.deviceBytes), gib(work.deviceGridBytes), gib(work.frameBytes),
                  gib(freeBytes));
    return what;
}

}  // namespace vdbm
