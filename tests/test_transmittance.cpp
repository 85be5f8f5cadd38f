// Transmittance along rays against closed forms (design.md, "Closed forms the tests use").
#include "density/procedural.h"
#include "test_util.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

namespace vdbm {
namespace {

using test::kAllVariants;

std::string nameOf(Attenuation a) { return attenuationName(a); }

/// Relative error of T against exp(-tau) computed in long double.
double relativeError(float t, long double tau)
{
    const long double exact = std::exp(-tau);
    return double(std::fabs((long double)t - exact) / exact);
}

/// Random rays through a sphere (sigma_t 1, density 1): T = exp(-sigma_t * 2 sqrt(r^2 - d^2)).
/// The density scale is chosen per ray so the optical depth is the one under test.
TEST(Transmittance, HomogeneousSphereMatchesChordForEveryVariant)
{
    std::mt19937 rng(11);
    std::uniform_real_distribution<float> uni(0.0f, 1.0f);
    for (Attenuation a : kAllVariants) {
        for (double tau : {1e-6, 1e-4, 1e-2, 1.0, 10.0, 40.0, 80.0}) {
            double worst = 0.0;
            for (int k = 0; k < 200; ++k) {
                ConstantSphere sphere{Vec3(0.3f, -0.2f, 0.1f), 1.5f, 1.0f};
                // A ray passing the centre at distance d along a random direction.
                const Vec3 dir = test::randomUnit(rng);
                Vec3 side = normalize(cross(dir, test::randomUnit(rng)));
                const float d = 0.95f * sphere.radius * uni(rng);
                const Vec3 closest = sphere.center + side * d;
                const Ray ray{closest - dir * 10.0f, dir};
                // The exact chord of the float ray as it was built, in long double.
                long double oc[3], b = 0, c = 0, a2 = 0;
                for (int i = 0; i < 3; ++i) {
                    oc[i] = (long double)ray.origin[i] - sphere.center[i];
                    a2 += (long double)ray.dir[i] * ray.dir[i];
                    b += oc[i] * ray.dir[i];
                    c += oc[i] * oc[i];
                }
                c -= (long double)sphere.radius * sphere.radius;
                const long double chord = 2.0L * std::sqrt(b * b - a2 * c) / a2;
                sphere.density = float(tau / double(chord));
                const long double exactTau = (long double)sphere.density * chord;
                const SceneView s = test::transmittanceView(1024);
                const Vec3 t = test::transmittance(sphere, s, ray, a);
                worst = std::max(worst, relativeError(t.x, exactTau));
            }
            EXPECT_LT(worst, 1e-5) << nameOf(a) << " tau=" << tau;
        }
    }
}

TEST(Transmittance, HomogeneousBoxMatchesSlabChordForEveryVariant)
{
    std::mt19937 rng(12);
    const Bounds box{Vec3(-1.0f, -0.5f, -2.0f), Vec3(1.5f, 0.7f, 0.5f)};
    std::uniform_real_distribution<float> inBox(0.0f, 1.0f);
    for (Attenuation a : kAllVariants) {
        for (double tau : {1e-6, 1e-3, 1.0, 20.0, 80.0}) {
            double worst = 0.0;
            for (int k = 0; k < 200; ++k) {
                const Vec3 p{box.lo.x + inBox(rng) * (box.hi.x - box.lo.x),
                             box.lo.y + inBox(rng) * (box.hi.y - box.lo.y),
                             box.lo.z + inBox(rng) * (box.hi.z - box.lo.z)};
                const Vec3 dir = test::randomUnit(rng);
                const Ray ray{p - dir * 20.0f, dir};
                // Exact chord in long double by the slab method.
                long double t0 = 0, t1 = 1e30L;
                for (int i = 0; i < 3; ++i) {
                    long double a0 = ((long double)box.lo[i] - ray.origin[i]) / ray.dir[i];
                    long double a1 = ((long double)box.hi[i] - ray.origin[i]) / ray.dir[i];
                    if (a0 > a1) std::swap(a0, a1);
                    t0 = std::max(t0, a0);
                    t1 = std::min(t1, a1);
                }
                const long double chord = t1 - t0;
                if (chord < 0.05L)
                    continue;  // grazing corners: the float clip's own error dominates
                ConstantBox field{box, float(tau / double(chord))};
                const SceneView s = test::transmittanceView(1024);
                const Vec3 t = test::transmittance(field, s, ray, a);
                worst = std::max(worst, relativeError(t.x, (long double)field.density * chord));
            }
            EXPECT_LT(worst, 1e-5) << nameOf(a) << " tau=" << tau;
        }
    }
}

/// Constant density over many steps, where every step rounds the same way: each variant, marched
/// directly for 10 to 4 million steps through thin to thick media (optical depth 1e-3 to 50),
/// ends within 2e-6 + 2e-7 tau (relative) of exp(-sigma_t dt n), computed from the same float
/// sigma_t dt in long double. The bound is what float inputs allow: sigma_t * dt itself rounds
/// by 2^-24, which tau carries. (A two-float T whose low part is never folded back into its
/// high part drifted by up to 6.6e-4 here at a million steps.)
TEST(Transmittance, ConstantDensityDoesNotDriftOverMillionsOfSteps)
{
    for (Attenuation a : kAllVariants)
        for (long steps : {10L, 1000L, 100000L, 1000000L, 4000000L})
            for (double tau : {1e-3, 0.03, 1.0, 10.0, 50.0}) {
                const float dt = float(tau / double(steps));
                const float sigma = 1.0f;
                const long double exact =
                    std::exp(-(long double)sigma * (long double)dt * (long double)steps);
                dispatchAttenuation(a, [&](auto tag) {
                    Transmittance<decltype(tag)::value> tr;
                    tr.begin(Vec3(sigma), dt);
                    for (long i = 0; i < steps; ++i) tr.add(1.0f);
                    const double err = double(std::fabs((long double)tr.value().x - exact) / exact);
                    EXPECT_LT(err, 2e-6 + 2e-7 * tau)
                        << nameOf(a) << " steps " << steps << " tau " << tau;
                });
            }
}

/// sigma_t * dt up to 1e4 and optical depth up to 1e4: T stays in [0, 1], never NaN, and is
/// exactly 0 once exp(-tau) is below the smallest normal float.
TEST(Transmittance, StaysBoundedAndUnderflowsToExactZero)
{
    const Bounds box{Vec3(-1.0f), Vec3(1.0f)};
    const Ray ray{Vec3(0.1f, 0.2f, -5.0f), Vec3(0, 0, 1)};
    for (Attenuation a : kAllVariants) {
        for (int steps : {1, 2, 10, 100, 1024}) {
            for (double tau : {0.0, 1e-8, 1.0, 50.0, 87.0, 88.0, 90.0, 200.0, 745.0, 1e3, 1e4}) {
                const float sigmaDt = float(tau / steps);
                ConstantBox field{box, float(tau / 2.0)};
                const SceneView s = test::transmittanceView(steps);
                const Vec3 t = test::transmittance(field, s, ray, a);
                for (int c = 0; c < 3; ++c) {
                    ASSERT_FALSE(std::isnan(t[c]))
                        << nameOf(a) << " steps=" << steps << " tau=" << tau;
                    ASSERT_GE(t[c], 0.0f);
                    ASSERT_LE(t[c], 1.0f);
                }
                if (tau >= 88.0) {
                    EXPECT_EQ(t.x, 0.0f) << nameOf(a) << " steps=" << steps << " tau=" << tau;
                } else if (tau <= 50.0) {
                    EXPECT_NEAR(t.x / std::exp(-tau), 1.0, 1e-4)
                        << nameOf(a) << " sigma*dt=" << sigmaDt;
                }
            }
        }
    }
}

/// Linear density along the ray, rho = a + b t: tau = sigma_t (a L + b L^2 / 2). The midpoint
/// rule integrates a linear function exactly, so only rounding is left at any step count.
TEST(Transmittance, LinearRampMatchesClosedForm)
{
    const Bounds box{Vec3(-1.0f, -1.0f, -1.0f), Vec3(1.0f, 1.0f, 1.0f)};
    LinearRamp ramp{box, 2.0f, Vec3(0.0f, 0.0f, 1.5f)};  // rho = 2 + 1.5 z, > 0 in the box
    const Ray ray{Vec3(0.2f, -0.3f, -4.0f), Vec3(0, 0, 1)};
    // Along the ray t in [3, 5], z = t - 4: rho = 2 + 1.5 (t - 4) = a + b s with s = t - 3.
    const double a = 2.0 - 1.5, b = 1.5, L = 2.0;
    const double tau = a * L + b * L * L / 2.0;
    for (Attenuation v : kAllVariants) {
        for (int steps : {1, 7, 64, 1024}) {
            const Vec3 t = test::transmittance(ramp, test::transmittanceView(steps), ray, v);
            EXPECT_NEAR(t.x / std::exp(-tau), 1.0, 2e-6) << nameOf(v) << " steps=" << steps;
        }
    }
}

/// Exponential height fog rho = rho0 exp(-h / H) along a ray with direction component dy:
/// tau = sigma_t rho0 H (e^{-h0/H} - e^{-h1/H}) / dy. The midpoint rule's error is O(dt^2):
/// doubling the steps must divide it by about 4.
TEST(Transmittance, ExponentialFogMatchesClosedFormWithSecondOrderError)
{
    LayeredFog fog;
    fog.box = Bounds{Vec3(-10.0f, 0.0f, -10.0f), Vec3(10.0f, 4.0f, 10.0f)};
    fog.layers[0] = FogLayer{1.5f, 0.0f, 0.5f};
    fog.count = 1;
    const Vec3 dir = normalize(Vec3(0.3f, 0.8f, -0.2f));
    const Ray ray{Vec3(0.5f, 0.0f, 0.3f) - dir * 1.0f, dir};
    // The ray enters at h0 = 0 (the box bottom) and leaves at h1 = 4 (the top).
    const double H = 0.5, rho0 = 1.5, h0 = 0.0, h1 = 4.0;
    const double tau = rho0 * H * (std::exp(-h0 / H) - std::exp(-h1 / H)) / double(dir.y);
    double previous = 0.0;
    for (int steps : {8, 16, 32, 64}) {
        const Vec3 t =
            test::transmittance(fog, test::transmittanceView(steps), ray, Attenuation::Pow);
        const double error = std::fabs(std::log(double(t.x)) + tau) / tau;
        if (previous > 0.0) {
            const double order = std::log2(previous / error);
            EXPECT_GT(order, 1.8) << "steps=" << steps << " error=" << error;
            EXPECT_LT(order, 2.2) << "steps=" << steps << " error=" << error;
        }
        previous = error;
    }
    EXPECT_LT(previous, 1e-3);
    for (Attenuation v : kAllVariants) {
        const Vec3 t = test::transmittance(fog, test::transmittanceView(4096), ray, v);
        EXPECT_NEAR(std::log(double(t.x)) / -tau, 1.0, 1e-5) << nameOf(v);
    }
}

}  // namespace
}  // namespace vdbm
