// Density fields: bounds and maxima must be conservative (the integrator and, later, empty-space
// skipping rely on them).
#include "density/field.h"

#include <gtest/gtest.h>

#include <random>

namespace vdbm {
namespace {

FieldLeaf noiseLeaf(float warp)
{
    FieldLeaf f;
    f.kind = FieldKind::Noise;
    f.noise.center = Vec3(0.2f, -0.1f, 0.0f);
    f.noise.radii = Vec3(1.2f, 0.7f, 1.0f);
    f.noise.amplitude = 0.8f;
    f.noise.threshold = 0.2f;
    f.noise.warp = warp;
    f.noise.density = 3.0f;
    return f;
}

FieldLeaf cutoutLeaf()
{
    FieldLeaf f;
    f.kind = FieldKind::SphereCutout;
    f.cutout = SphereCutout{Vec3(), 1.0f, Vec3(0.5f, 0.0f, 0.0f), 0.6f, 2.0f, 0.1f};
    return f;
}

FieldLeaf fogLeaf()
{
    FieldLeaf f;
    f.kind = FieldKind::LayeredFog;
    f.fog.box = Bounds{Vec3(-2.0f, -0.5f, -2.0f), Vec3(2.0f, 2.0f, 2.0f)};
    f.fog.layers[0] = FogLayer{0.5f, 0.0f, 0.4f};
    f.fog.layers[1] = FogLayer{0.1f, 1.0f, 2.0f};
    f.fog.count = 2;
    return f;
}

/// No sample outside the bounds has density, and none inside exceeds the maximum.
TEST(Density, BoundsAndMaximaAreConservative)
{
    std::mt19937 rng(5);
    for (const FieldLeaf& leaf : {noiseLeaf(0.0f), noiseLeaf(0.7f), cutoutLeaf(), fogLeaf()}) {
        const Bounds b = leaf.bounds();
        const Vec3 size = b.hi - b.lo;
        std::uniform_real_distribution<float> u(-0.5f, 1.5f);
        int inside = 0, nonZero = 0;
        for (int i = 0; i < 200000; ++i) {
            const Vec3 p = b.lo + Vec3(u(rng), u(rng), u(rng)) * size;
            const float d = leaf.visit([&](const auto& f) { return f(p); });
            ASSERT_GE(d, 0.0f);
            ASSERT_LE(d, leaf.maxDensity() * (1.0f + 1e-6f));
            if (!b.contains(p)) {
                ASSERT_EQ(d, 0.0f) << "density outside the bounds, kind " << int(leaf.kind);
            }
            inside += b.contains(p);
            nonZero += d > 0.0f;
        }
        EXPECT_GT(nonZero, inside / 50) << "kind " << int(leaf.kind) << " is almost empty";
    }
}

TEST(Density, SphereCutoutIsEmptyInsideTheCut)
{
    const SphereCutout c{Vec3(), 1.0f, Vec3(0.5f, 0.0f, 0.0f), 0.4f, 2.0f, 0.0f};
    EXPECT_EQ(c(Vec3(0.5f, 0.0f, 0.0f)), 0.0f);
    EXPECT_EQ(c(Vec3(-0.5f, 0.0f, 0.0f)), 2.0f);
    EXPECT_EQ(c(Vec3(0.0f, 1.1f, 0.0f)), 0.0f);
}

TEST(Density, NoiseIsBoundedAndDeterministic)
{
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> u(-100.0f, 100.0f);
    float lo = 1.0f, hi = -1.0f;
    for (int i = 0; i < 100000; ++i) {
        const Vec3 p{u(rng), u(rng), u(rng)};
        const float n = gradientNoise(p, 9u);
        ASSERT_EQ(n, gradientNoise(p, 9u));
        lo = std::min(lo, n);
        hi = std::max(hi, n);
    }
    EXPECT_GE(lo, -1.0f);
    EXPECT_LE(hi, 1.0f);
    EXPECT_LT(lo, -0.5f);  // the noise uses its range
    EXPECT_GT(hi, 0.5f);
}

TEST(Density, SumAddsLeavesAndMergesBounds)
{
    DensitySpec spec;
    spec.leaves = {cutoutLeaf(), fogLeaf()};
    const float sum =
        dispatchField(spec, [](const auto& f) { return makeSampler(f)(Vec3(-0.5f, 0.0f, 0.0f)); });
    const float a = cutoutLeaf().visit([](const auto& f) { return f(Vec3(-0.5f, 0.0f, 0.0f)); });
    const float b = fogLeaf().visit([](const auto& f) { return f(Vec3(-0.5f, 0.0f, 0.0f)); });
    EXPECT_FLOAT_EQ(sum, a + b);
    const Bounds merged = dispatchField(spec, [](const auto& f) { return f.bounds(); });
    EXPECT_EQ(merged.lo.x, -2.0f);
    EXPECT_EQ(merged.hi.y, 2.0f);
}

}  // namespace
}  // namespace vdbm
