// Numerics at the extremes (issue 6): a million steps, sigma_t * dt far above 1, optical depth
// past float underflow, a volume 1e6 units from the origin, grazing rays and zero-length
// segments, extreme media and lights in full renders. No NaN or Inf may reach a pixel.
#include "density/field.h"
#include "march/render.h"
#include "test_util.h"

#include <gtest/gtest.h>

#include <cmath>

namespace vdbm {
namespace {

using test::kAllVariants;

/// Exact chord of a float ray through a sphere, in long double.
long double chordOf(const Ray& ray, Vec3 center, float radius)
{
    long double b = 0, c = 0, a2 = 0;
    for (int i = 0; i < 3; ++i) {
        const long double oc = (long double)ray.origin[i] - center[i];
        a2 += (long double)ray.dir[i] * ray.dir[i];
        b += oc * ray.dir[i];
        c += oc * oc;
    }
    c -= (long double)radius * radius;
    const long double disc = b * b - a2 * c;
    return disc > 0 ? 2.0L * std::sqrt(disc) / a2 : 0.0L;
}

// 1e6 steps through a homogeneous sphere: the per-step rounding of every variant stays
// bounded (the incremental variant's drift is what this measures: < 1e-5 relative).
TEST(Extremes, MillionStepsStayAccurate)
{
    const ConstantSphere sphere{Vec3(0.1f, 0.2f, -0.3f), 1.0f, 1.0f};
    const Ray ray{Vec3(0.1f, 0.5f, 5.0f), normalize(Vec3(0.0f, -0.05f, -1.0f))};
    const long double chord = chordOf(ray, sphere.center, sphere.radius);
    for (double tau : {1e-3, 1.0, 20.0}) {
        const SceneView s = test::transmittanceView(1000000, Vec3(float(tau / double(chord))));
        const long double exact = std::exp(-(long double)s.medium.sigmaS.x * chord);
        for (Attenuation a : kAllVariants) {
            const float t = test::transmittance(sphere, s, ray, a).x;
            EXPECT_NEAR(double(t / exact), 1.0, 1e-5) << "variant " << int(a) << " tau " << tau;
        }
    }
}

// sigma_t * dt of 50 in one step: exp(-50) exactly to float precision; of 1e4 per step:
// T flushes to exactly 0; radiance stays finite in both.
TEST(Extremes, HugeSigmaDtPerStep)
{
    const ConstantSphere sphere{Vec3(0.0f), 1.0f, 1.0f};
    const Ray ray{Vec3(0.0f, 0.0f, 5.0f), Vec3(0.0f, 0.0f, -1.0f)};  // chord 2
    for (Attenuation a : kAllVariants) {
        SceneView s = test::transmittanceView(1, Vec3(25.0f));
        EXPECT_NEAR(test::transmittance(sphere, s, ray, a).x / std::exp(-50.0), 1.0, 1e-5)
            << "variant " << int(a);
        s = test::transmittanceView(4, Vec3(2e4f));
        EXPECT_EQ(test::transmittance(sphere, s, ray, a).x, 0.0f) << "variant " << int(a);
    }
}

// A sphere of radius 100 placed 1e6 units from the origin, seen from 300 units away: positions
// carry float's 1/16 unit there, but the clip is in double precision and the step positions are
// parameters along the ray, so the chord's optical depth holds to 1e-3.
TEST(Extremes, VolumeFarFromTheOrigin)
{
    const Vec3 c(1.0e6f, -2.0e5f, 5.0e5f);
    const ConstantSphere sphere{c, 100.0f, 1.0f};
    const std::vector<Ray> rays = test::raysToward(c);
    for (size_t k = 0; k < rays.size(); ++k) {
        const Ray& ray = rays[k];
        const long double chord = chordOf(ray, sphere.center, sphere.radius);
        ASSERT_GT(chord, 50.0L);
        const SceneView s = test::transmittanceView(1000, Vec3(float(2.0 / double(chord))));
        const long double exact = std::exp(-(long double)s.medium.sigmaS.x * chord);
        for (Attenuation a : kAllVariants) {
            const float t = test::transmittance(sphere, s, ray, a).x;
            EXPECT_NEAR(double(t / exact), 1.0, 1e-3) << "ray " << k << " variant " << int(a);
        }
    }
}

// Rays grazing a box along a face, through an edge, a corner, and tangent to a sphere: T in
// [0, 1], finite, and 1 where the chord has no length.
TEST(Extremes, GrazingRaysAndZeroLengthSegments)
{
    const ConstantBox box{Bounds{Vec3(-1.0f), Vec3(1.0f)}, 3.0f};
    const ConstantSphere sphere{Vec3(0.0f), 1.0f, 3.0f};
    const std::vector<Ray> rays = test::grazingRays();
    for (const Ray& ray : rays)
        for (Attenuation a : kAllVariants) {
            const SceneView s = test::transmittanceView(64);
            for (const Vec3 t :
                 {test::transmittance(box, s, ray, a), test::transmittance(sphere, s, ray, a)})
                for (int ch = 0; ch < 3; ++ch) {
                    EXPECT_TRUE(std::isfinite(t[ch]));
                    EXPECT_GE(t[ch], 0.0f);
                    EXPECT_LE(t[ch], 1.0f);
                }
        }
    // The ray leaving from the corner has a zero-length segment: nothing is marched.
    const SceneView s = test::transmittanceView(64);
    const RaySample r = marchRay<Attenuation::Incremental>(box, s, rays[4], 1u, NoInscatter{});
    EXPECT_EQ(r.transmittance.x, 1.0f);
    EXPECT_EQ(r.primarySamples, 0u);
}

// Full renders with absurd but valid media and lights: huge and tiny extinction, huge light
// intensities, point lights inside the medium, strong forward and backward scattering. Every
// pixel is finite, alpha in [0, 1].
TEST(Extremes, NoNanOrInfReachesAPixel)
{
    const DensitySpec spec = test::noiseCloud();
    struct Case {
        float sigma, intensity, g;
        Vec3 light;
    };
    const Case cases[] = {{1e6f, 1.0f, 0.0f, Vec3(0.0f, 3.0f, 0.0f)},
                          {1e-6f, 1.0f, 0.0f, Vec3(0.0f, 3.0f, 0.0f)},
                          {20.0f, 1e30f, 0.99f, Vec3(0.0f, 3.0f, 0.0f)},
                          {20.0f, 1.0f, -0.99f, Vec3(0.0f, 0.0f, 0.0f)},  // light in the cloud
                          {20.0f, 1.0f, 0.5f, Vec3(0.3f, 0.0f, 0.0f)}};
    for (const Case& c : cases)
        for (Attenuation a : kAllVariants) {
            RenderJob job;
            job.width = 48;
            job.height = 32;
            job.camera.position = Vec3(0.0f, 0.0f, 4.0f);
            job.medium.sigmaA = Vec3(0.1f * c.sigma);
            job.medium.sigmaS = Vec3(c.sigma);
            job.medium.g = c.g;
            Light l;
            l.type = LightType::Point;
            l.position = c.light;
            l.intensity = c.intensity;
            job.lights.push_back(l);
            job.march.steps = 32;
            job.march.shadowSteps = 8;
            job.march.attenuation = a;
            Image image;
            renderCpu(spec, job, image);
            for (size_t i = 0; i < image.rgba.size(); ++i) {
                ASSERT_TRUE(std::isfinite(image.rgba[i]))
                    << "sigma " << c.sigma << " variant " << int(a) << " value " << i;
                if (i % 4 == 3) {
                    ASSERT_GE(image.rgba[i], 0.0f);
                    ASSERT_LE(image.rgba[i], 1.0f);
                }
            }
        }
}

}  // namespace
}  // namespace vdbm
