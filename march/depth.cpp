#include "march/depth.h"

#include "march/integrator.h"

#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <cmath>
#include <limits>
#include <memory>

namespace vdbm {

namespace {

struct PixelDepth {
    float z, mean;
};

template <class Sampler>
PixelDepth depthAlong(const Sampler& density, const SceneView& s, const Ray& ray)
{
    constexpr float kNone = std::numeric_limits<float>::infinity();
    const Vec3 sigmaT = s.medium.sigmaT();
    // Camera-space depth per unit of ray distance (1 for an orthographic camera).
    const float depthPerT = dot(ray.dir, s.camera.forward);
    const auto along = alongRay(density, ray);
    Vec3 T{1.0f};
    double taken = 0.0, weighted = 0.0;
    float z = kNone;
    forEachSegment(density, ray, 0.0f, kInf, [&](const Interval& seg) {
        const int n = stepsFor(seg.length, s.march.steps, s.march.stepSize);
        if (n <= 0) return true;
        const float dt = seg.length / float(n);
        for (int i = 0; i < n; ++i) {
            const float rho = along(seg.t0 + (float(i) + 0.5f) * dt);
            if (!(rho > s.march.minDensity)) continue;
            const float before = (T.x + T.y + T.z) / 3.0f;
            T = T * Vec3(expf(-sigmaT.x * rho * dt), expf(-sigmaT.y * rho * dt),
                         expf(-sigmaT.z * rho * dt));
            const float after = (T.x + T.y + T.z) / 3.0f;
            const double w = double(before) - double(after);
            taken += w;
            weighted += w * double(seg.t0 + (float(i) + 0.5f) * dt);
            if (z == kNone && before > 0.5f && after <= 0.5f) {
                // Within the step, the mean T falls as one exponential from before to after.
                const float f = logf(before / 0.5f) / logf(before / after);
                z = (seg.t0 + (float(i) + f) * dt) * depthPerT;
            }
            if (after <= 0.0f) return false;
        }
        return true;
    });
    return {z, taken > 1e-7 ? float(weighted / taken) * depthPerT : kNone};
}

}  // namespace

DepthLayers renderDepthCpu(const DensitySpec& density, const RenderJob& job, int threads)
{
    validateJob(job);
    std::unique_ptr<tbb::global_control> limit;
    if (threads > 0)
        limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                      size_t(threads));
    const PixelWindow window = job.region();
    DepthLayers out;
    out.width = window.width;
    out.height = window.height;
    out.z.assign(size_t(window.width) * window.height, 0.0f);
    out.mean.assign(out.z.size(), 0.0f);
    const SceneView view = makeSceneView(job, job.lights.data());
    dispatchField(density, [&](const auto& field) {
        tbb::parallel_for(0, window.height, [&](int y) {
            const auto& sampler = makeSampler(field);
            for (int x = 0; x < window.width; ++x) {
                const Ray ray =
                    view.camera.ray(float(window.x + x) + 0.5f, float(window.y + y) + 0.5f,
                                    view.width, view.height);
                const PixelDepth d = depthAlong(sampler, view, ray);
                out.z[size_t(y) * window.width + x] = d.z;
                out.mean[size_t(y) * window.width + x] = d.mean;
            }
        });
        return 0;
    });
    return out;
}

}  // namespace vdbm
