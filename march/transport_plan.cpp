#include "march/transport_plan.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace vdbm {

TransportPlan planTransport(const DensitySpec& density, const RenderJob& job)
{
    constexpr int kProbes = 5;          // probe rays per image side
    constexpr double kMaxDepth = 50.0;  // beyond it nothing is seen through: no need to know more
    RenderJob probe = job;
    probe.lights.clear();
    probe.march = MarchSettings{};
    probe.march.steps = 256;
    const SceneView view = makeSceneView(probe, nullptr);
    double depth = 0.0;
    dispatchField(density, [&](const auto& field) {
        const auto& sampler = makeSampler(field);
        for (int j = 0; j < kProbes; ++j)
            for (int i = 0; i < kProbes; ++i) {
                const float px = (float(i) + 0.5f) / kProbes * float(job.width);
                const float py = (float(j) + 0.5f) / kProbes * float(job.height);
                const Ray ray = view.camera.ray(px, py, job.width, job.height);
                const Vec3 T =
                    marchRay<Attenuation::OpticalDepth>(sampler, view, ray, 1u, NoInscatter{})
                        .transmittance;
                const double t = (double(T.x) + T.y + T.z) / 3.0;
                depth = std::max(depth, t > 0.0 ? std::min(kMaxDepth, -std::log(t)) : kMaxDepth);
            }
    });
    TransportPlan plan;
    plan.depth = depth;
    plan.albedo = double(maxComponent(job.medium.albedo()));
    plan.reach = plan.albedo * (1.0 - std::exp(-depth / 2.0));
    char why[200];
    if (plan.reach < 0.1) {
        plan.transport = Transport::Single;
        std::snprintf(why, sizeof why,
                      "single: optical depth %.2g, albedo %.2f: multiple scattering adds little "
                      "(reach %.2f < 0.1)",
                      depth, plan.albedo, plan.reach);
    } else if (plan.reach < 0.5) {
        plan.transport = Transport::Octaves;
        plan.octaves.count = Octaves::kApproximation;
        std::snprintf(why, sizeof why,
                      "octaves (%d): optical depth %.2g, albedo %.2f: a moderate share scatters "
                      "again (reach %.2f < 0.5)",
                      plan.octaves.count, depth, plan.albedo, plan.reach);
    } else {
        plan.transport = Transport::Path;
        // Bounces until albedo^n falls below 1e-3 (without absorption: no limit but 1e6).
        const double n =
            plan.albedo < 1.0 ? std::ceil(std::log(1e-3) / std::log(plan.albedo)) : 1e6;
        plan.bounces = int(std::clamp(n, 2.0, 1e6));
        std::snprintf(why, sizeof why,
                      "path (%d bounces): optical depth %.2g, albedo %.2f: most scattered light "
                      "scatters again (reach %.2f)",
                      plan.bounces, depth, plan.albedo, plan.reach);
    }
    plan.why = why;
    return plan;
}

}  // namespace vdbm
