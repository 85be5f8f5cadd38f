// The environment light: the lat-long map's density and its sampling against uniform sampling,
// the skies' radiance, the background rays see, and single scattering of a constant sky in a
// homogeneous sphere against a 2-D quadrature (the scene keys: test_scene.cpp).
#include "march/render.h"
#include "test_util.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace vdbm {
namespace {

/// A lat-long map of width 2h x h: `base` everywhere, `bright` at one texel.
EnvironmentSpec oneBrightTexel(int h, float base, float bright, int column, int row,
                               float rotationDegrees = 0.0f)
{
    std::vector<Vec3> texels(size_t(2 * h) * size_t(h), Vec3(base));
    texels[size_t(row) * size_t(2 * h) + size_t(column)] = Vec3(bright, 0.5f * bright, bright);
    return mapEnvironment(std::move(texels), 2 * h, h, 1.0f, rotationDegrees);
}

/// The view of a spec (makeSceneView's), its pointers into the spec.
Environment viewOf(const EnvironmentSpec& spec)
{
    RenderJob job;
    job.environment = spec;
    Environment e = makeSceneView(job, nullptr).environment;
    e.map.texels = spec.texels.data();
    e.map.rowCdf = spec.rowCdf.data();
    e.map.columnCdf = spec.columnCdf.data();
    return e;
}

/// The integral of f(w) dw over the sphere by the midpoint rule in (polar angle, longitude):
/// for n a multiple of a map's height, its cells hold whole quadrature cells.
template <class F>
double sphereQuadrature(int n, F&& f)
{
    double sum = 0.0;
    const double dTheta = M_PI / n, dPhi = 2.0 * M_PI / (2 * n);
    for (int i = 0; i < n; ++i) {
        const double theta = (i + 0.5) * dTheta;
        for (int j = 0; j < 2 * n; ++j) {
            const double phi = (j + 0.5) * dPhi;
            const Vec3 w(float(std::sin(theta) * std::cos(phi)), float(std::cos(theta)),
                         float(std::sin(theta) * std::sin(phi)));
            sum += f(w) * std::sin(theta) * dTheta * dPhi;
        }
    }
    return sum;
}

/// The map's density integrates to 1 over the sphere, and the texel a direction falls in is the
/// texel the OpenEXR convention names: +z at the centre column, +x a quarter to the left of it,
/// +y along the top row.
TEST(Environment, MapDensityIntegratesToOneInOpenExrsConvention)
{
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> u(0.0f, 2.0f);
    std::vector<Vec3> texels(32 * 16);
    for (Vec3& t : texels) t = Vec3(u(rng), u(rng), u(rng));
    const EnvironmentSpec spec = mapEnvironment(texels, 32, 16, 1.0f, 0.0f);
    const Environment env = viewOf(spec);
    EXPECT_NEAR(sphereQuadrature(256, [&](Vec3 w) { return env.map.pdf(w); }), 1.0, 1e-5);
    int column = 0, row = 0;
    float polar = 0.0f;
    env.map.cell(Vec3(0, 0, 1), column, row, polar);
    EXPECT_EQ(column, 16);
    env.map.cell(normalize(Vec3(1, 0.01f, 1e-3f)), column, row, polar);
    EXPECT_EQ(column, 8);
    EXPECT_EQ(row, 7);
    env.map.cell(normalize(Vec3(0.01f, 1, 0.01f)), column, row, polar);
    EXPECT_EQ(row, 0);
    // A sampled direction lies in a texel of non-zero weight and is a unit vector.
    for (uint32_t k = 0; k < 1000; ++k) {
        const Vec3 w =
            env.map.sample(hashToUnit(hashCombine(k, 1u)), hashToUnit(hashCombine(k, 2u)));
        EXPECT_NEAR(length(w), 1.0f, 1e-5f);
        EXPECT_GT(env.map.pdf(w), 0.0f);
    }
}

/// The direction at texel coordinates (x from the left edge, y from the top) of a w x h map.
Vec3 atTexel(float x, float y, int w, int h)
{
    const float polar = float(M_PI) * y / float(h);
    const float longitude = float(M_PI) - 2.0f * float(M_PI) * x / float(w);
    return {std::sin(polar) * std::sin(longitude), std::cos(polar),
            std::sin(polar) * std::cos(longitude)};
}

/// The map's radiance is its texel at a texel's centre and bilinear between centres: across the
/// longitude seam (column w - 1 beside column 0) and between rows; above the top row's centres
/// it is the top row's.
TEST(Environment, MapRadianceIsBilinearBetweenTexelCentres)
{
    const int w = 4, h = 2;
    std::vector<Vec3> texels(w * h);
    for (int k = 0; k < w * h; ++k) texels[k] = Vec3(float(k + 1), float(10 * (k + 1)), 0.5f);
    const EnvironmentSpec spec = mapEnvironment(texels, w, h, 1.0f, 0.0f);
    const Environment env = viewOf(spec);
    const auto at = [&](float x, float y) { return env.map.radiance(atTexel(x, y, w, h)); };
    const auto texel = [&](int column, int row) { return texels[row * w + column]; };
    const auto near = [](Vec3 a, Vec3 b) { return length(a - b) <= 1e-4f * length(b); };
    for (int row = 0; row < h; ++row)
        for (int column = 0; column < w; ++column)
            EXPECT_TRUE(near(at(column + 0.5f, row + 0.5f), texel(column, row)))
                << column << ", " << row;
    EXPECT_TRUE(near(at(2.0f, 0.5f), (texel(1, 0) + texel(2, 0)) * 0.5f));
    EXPECT_TRUE(near(at(2.25f, 0.5f), texel(1, 0) * 0.25f + texel(2, 0) * 0.75f));
    EXPECT_TRUE(near(at(0.0f + 1e-4f, 1.5f), (texel(3, 1) + texel(0, 1)) * 0.5f));
    EXPECT_TRUE(near(at(float(w) - 1e-4f, 1.5f), (texel(3, 1) + texel(0, 1)) * 0.5f));
    EXPECT_TRUE(near(at(1.5f, 1.0f), (texel(1, 0) + texel(1, 1)) * 0.5f));
    EXPECT_TRUE(near(at(1.5f, 0.2f), texel(1, 0)));
    EXPECT_TRUE(near(at(1.5f, 1.9f), texel(1, 1)));
}

struct Estimate {
    double mean = 0.0, stderr_ = 0.0;
};

/// The integral of L(w) phase(w . d) over the sphere: by Environment::sample (the map's
/// importance sampling mixed with the phase function's), and by uniform directions.
Estimate sampled(const Environment& env, Vec3 d, float g, int n, uint32_t seed)
{
    double sum = 0.0, sum2 = 0.0;
    for (int k = 0; k < n; ++k) {
        const uint32_t key = hashCombine(seed, uint32_t(k));
        const EnvironmentSample s =
            env.sample(d, g, hashToUnit(hashCombine(key, 1u)), hashToUnit(hashCombine(key, 2u)),
                       hashToUnit(hashCombine(key, 3u)));
        const double v = luminance(s.value) * phaseHG(dot(s.toLight, d), g);
        sum += v;
        sum2 += v * v;
    }
    const double mean = sum / n;
    return {mean, std::sqrt(std::max(0.0, sum2 / n - mean * mean) / n)};
}
Estimate uniform(const Environment& env, Vec3 d, float g, int n, uint32_t seed)
{
    std::mt19937 rng(seed);
    double sum = 0.0, sum2 = 0.0;
    for (int k = 0; k < n; ++k) {
        const Vec3 w = test::randomUnit(rng);
        const double v = luminance(env.radiance(w)) * phaseHG(dot(w, d), g) * 4.0 * M_PI;
        sum += v;
        sum2 += v * v;
    }
    const double mean = sum / n;
    return {mean, std::sqrt(std::max(0.0, sum2 / n - mean * mean) / n)};
}

/// A map with one bright texel (a sun of 1/512 of the texels holding 90% of the light): its
/// importance sampling converges to what uniform sampling does (z-test, fixed seeds), and to
/// the quadrature (in the map's frame, its cells whole: to 1e-5), turned or not, with a
/// smaller error from a tenth of the samples.
TEST(Environment, ImportanceSamplingAgreesWithUniformSampling)
{
    for (const float rotation : {0.0f, 37.0f}) {
        const EnvironmentSpec spec = oneBrightTexel(16, 0.02f, 300.0f, 9, 5, rotation);
        const Environment env = viewOf(spec);
        for (const float g : {0.0f, 0.7f}) {
            const Vec3 d = normalize(Vec3(0.3f, -0.5f, 0.8f));
            const double exact = sphereQuadrature(512, [&](Vec3 m) {
                return double(luminance(env.map.radiance(m))) * phaseHG(dot(env.fromMap(m), d), g);
            });
            const Estimate is = sampled(env, d, g, 100000, 11u);
            const Estimate un = uniform(env, d, g, 1000000, 12u);
            const double z = (is.mean - un.mean) / std::hypot(is.stderr_, un.stderr_);
            EXPECT_LT(std::fabs(z), 4.0) << "rotation " << rotation << ", g " << g;
            EXPECT_LT(std::fabs(is.mean - exact), 4.0 * is.stderr_ + 1e-4 * exact)
                << "rotation " << rotation << ", g " << g << ": " << is.mean << " vs " << exact;
            // Ten times the samples of uniform sampling still leave it the noisier.
            EXPECT_LT(is.stderr_, un.stderr_) << "rotation " << rotation << ", g " << g;
        }
    }
}

/// Constant and gradient skies are sampled by the phase function: for a constant sky every
/// sample's value times the phase is the sky's radiance.
TEST(Environment, SkiesRadianceAndPhaseSampling)
{
    const Environment sky = viewOf(gradientEnvironment(Vec3(0.2f, 0.4f, 1.0f), Vec3(1.0f)));
    EXPECT_NEAR(sky.radiance(Vec3(0, 1, 0)).z, 1.0f, 1e-6f);
    EXPECT_NEAR(sky.radiance(Vec3(0, 1, 0)).x, 0.2f, 1e-6f);
    EXPECT_NEAR(sky.radiance(normalize(Vec3(1, 1, 0))).x, 1.0f - 0.8f * std::sqrt(0.5f), 1e-6f);
    EXPECT_EQ(sky.radiance(Vec3(0, -1, 0)).x, 1.0f);
    const Environment constant = viewOf(constantEnvironment(Vec3(0.5f, 1.0f, 2.0f)));
    const Vec3 d = normalize(Vec3(1, 2, 3));
    for (uint32_t k = 0; k < 100; ++k) {
        const EnvironmentSample s = constant.sample(d, 0.6f, hashToUnit(hashCombine(k, 1u)),
                                                    hashToUnit(hashCombine(k, 2u)), 0.5f);
        EXPECT_NEAR(s.value.z * phaseHG(dot(s.toLight, d), 0.6f), 2.0f, 2e-5f);
    }
    EXPECT_EQ(constantEnvironment(Vec3(0.0f)).type, EnvironmentType::None);
    EXPECT_EQ(mapEnvironment(std::vector<Vec3>(8, Vec3(0.0f)), 4, 2, 1.0f, 0.0f).type,
              EnvironmentType::None);
    EXPECT_THROW(mapEnvironment(std::vector<Vec3>(8, Vec3(-1.0f)), 4, 2, 1.0f, 0.0f),
                 std::invalid_argument);
    EXPECT_THROW(mapEnvironment(std::vector<Vec3>(9, Vec3(1.0f)), 3, 3, 1.0f, 0.0f),
                 std::invalid_argument);
}

/// Rays that miss the medium see the environment in their direction, with alpha 0.
TEST(Environment, RaysThatMissTheMediumSeeIt)
{
    const DensitySpec density = test::constantSphere(Vec3(0, 0, -100), 1.0f);  // behind the camera
    RenderJob job;
    job.width = 8;
    job.height = 4;
    job.camera.position = Vec3(0, 0, 0);
    job.camera.lookAt = Vec3(0, 0, 1);
    job.camera.fovDegrees = 90.0f;
    job.environment = oneBrightTexel(8, 0.5f, 4.0f, 3, 2, 20.0f);
    Image image;
    renderCpu(density, job, image, {}, 1);
    const SceneView view = makeSceneView(job, nullptr);
    for (int y = 0; y < job.height; ++y)
        for (int x = 0; x < job.width; ++x) {
            const Ray ray = view.camera.ray(x + 0.5f, y + 0.5f, job.width, job.height);
            const Vec3 expected = view.environment.radiance(ray.dir);
            const float* p = &image.rgba[(size_t(y) * job.width + x) * 4];
            EXPECT_EQ(p[0], expected.x) << x << ", " << y;
            EXPECT_EQ(p[1], expected.y) << x << ", " << y;
            EXPECT_EQ(p[3], 0.0f);
        }
}

/// Single scattering along the centre ray of a homogeneous sphere (radius R, extinction
/// sigma, albedo 1, HG g) inside a constant sky of radiance 1:
///     L = int_0^2R sigma e^(-sigma t) 2 pi int_-1^1 p(mu) e^(-sigma s(t - R, mu)) dmu dt
///         + e^(-2 sigma R),
/// s(a, mu) = -a mu + sqrt(R^2 - a^2 (1 - mu^2)) the distance from the point a along the ray
/// (from the centre) to the surface in the direction at cosine mu to the ray. Gauss-Legendre in
/// t (panels) and mu (split at 0, where s has a kink at the ends of the chord).
double sphereUnderSky(double R, double sigma, double g, int panels)
{
    static const double x[8] = {-0.9602898564975363, -0.7966664774136267, -0.5255324099163290,
                                -0.1834346424956498, 0.1834346424956498,  0.5255324099163290,
                                0.7966664774136267,  0.9602898564975363};
    static const double w[8] = {0.1012285362903763, 0.2223810344533745, 0.3137066458778873,
                                0.3626837833783620, 0.3626837833783620, 0.3137066458778873,
                                0.2223810344533745, 0.1012285362903763};
    const auto phase = [&](double mu) {
        const double d = 1.0 + g * g - 2.0 * g * mu;
        return (1.0 - g * g) / (4.0 * M_PI * d * std::sqrt(d));
    };
    double total = 0.0;
    const double dt = 2.0 * R / panels, dmu = 1.0 / panels;
    for (int i = 0; i < panels; ++i)
        for (int a = 0; a < 8; ++a) {
            const double t = (i + 0.5 + 0.5 * x[a]) * dt;
            const double along = t - R;
            double inner = 0.0;
            for (int j = 0; j < 2 * panels; ++j)
                for (int b = 0; b < 8; ++b) {
                    const double mu = -1.0 + (j + 0.5 + 0.5 * x[b]) * dmu;
                    const double s = -along * mu + std::sqrt(std::max(
                                                       0.0, R * R - along * along * (1 - mu * mu)));
                    inner += 0.5 * dmu * w[b] * phase(mu) * std::exp(-sigma * s);
                }
            total += 0.5 * dt * w[a] * sigma * std::exp(-sigma * t) * 2.0 * M_PI * inner;
        }
    return total + std::exp(-2.0 * sigma * R);
}

/// The quadrature converges (to 1e-7 between 64 and 128 panels), and the renderer's single
/// scattering of the sky matches it: the march estimator within 4 standard errors plus its
/// step bias (1e-5), ratio and delta tracking within 4 standard errors. The rays are the
/// centre ray's, offset by at most 5e-4 (the chord moves by 1e-7).
TEST(Environment, SphereUnderAConstantSkyMatchesQuadrature)
{
    const double R = 1.0, sigma = 1.0, g = 0.3;
    const double reference = sphereUnderSky(R, sigma, g, 128);
    ASSERT_NEAR(sphereUnderSky(R, sigma, g, 64), reference, 1e-7);
    const DensitySpec density = test::constantSphere(Vec3(0.0f), float(R));
    RenderJob job;
    job.camera.projection = Projection::Orthographic;
    job.camera.position = Vec3(0, 0, 5);
    job.camera.lookAt = Vec3(0, 0, 0);
    job.camera.frameWidth = 1e-3f;
    job.medium.sigmaA = Vec3(0.0f);
    job.medium.sigmaS = Vec3(float(sigma));
    job.medium.g = float(g);
    job.environment = constantEnvironment(Vec3(1.0f));
    struct Case {
        Estimator estimator;
        int side, spp, envSamples;
        double bias;
    };
    for (const Case c :
         {Case{Estimator::March, 16, 4, 8, 1e-5}, Case{Estimator::Ratio, 32, 8, 1, 0.0},
          Case{Estimator::Delta, 32, 8, 1, 0.0}}) {
        job.march.estimator = c.estimator;
        job.march.steps = 512;
        job.march.shadowSteps = 16;
        job.march.spp = c.spp;
        job.march.jitter = true;
        job.width = job.height = c.side;
        job.environment.samples = c.envSamples;
        Image image;
        renderCpu(density, job, image);
        const test::ChannelMean m = test::channelMean(image, 0);
        EXPECT_LT(std::fabs(m.mean - reference), 4.0 * m.stderr_ + c.bias)
            << estimatorName(c.estimator) << ": " << m.mean << " vs " << reference << " (stderr "
            << m.stderr_ << ")";
        EXPECT_LT(m.stderr_, 0.01) << estimatorName(c.estimator);
    }
}

/// The path transport reaches a map two ways, by its sampled directions at each scattering
/// event and by escaping paths, weighted by the balance heuristic: with one bounce it renders
/// the single scattering that the march estimator does (whose directions mix the map and the
/// phase function, ImportanceSamplingAgreesWithUniformSampling), under a sun that holds most of
/// the light, at 1 and 4 directions per event; and the weights sum to 1.
TEST(Environment, PathsWeighMapDirectionsAgainstEscapes)
{
    const DensitySpec density = test::constantSphere(Vec3(0.0f), 1.0f);
    RenderJob job;
    job.camera.projection = Projection::Orthographic;
    job.camera.position = Vec3(0, 0, 5);
    job.camera.lookAt = Vec3(0, 0, 0);
    job.camera.frameWidth = 1.2f;
    job.medium.sigmaA = Vec3(0.2f);
    job.medium.sigmaS = Vec3(1.5f);
    job.medium.g = 0.5f;
    job.environment = oneBrightTexel(16, 0.05f, 300.0f, 9, 5);
    job.march.jitter = true;
    job.width = job.height = 24;

    job.march.estimator = Estimator::March;
    job.march.steps = 256;
    job.march.shadowSteps = 64;
    job.march.spp = 16;
    job.environment.samples = 4;
    Image reference;
    renderCpu(density, job, reference);
    const test::ChannelMean expected = test::channelMean(reference, 0);

    job.march.transport = Transport::Path;
    job.march.bounces = 1;
    job.march.spp = 64;
    for (const int samples : {1, 4}) {
        job.environment.samples = samples;
        const SceneView view = makeSceneView(job, nullptr);
        ASSERT_TRUE(view.environment.withEscapes);
        ASSERT_EQ(view.sources(), samples);
        Image image;
        renderCpu(density, job, image);
        const test::ChannelMean m = test::channelMean(image, 0);
        const double z = (m.mean - expected.mean) / std::hypot(m.stderr_, expected.stderr_);
        EXPECT_LT(std::fabs(z), 4.0)
            << samples << " directions: " << m.mean << " vs " << expected.mean << " (stderr "
            << m.stderr_ << ", " << expected.stderr_ << ")";
    }

    // The weights of the two strategies for one direction sum to 1: the map's N directions at
    // N pdf_map / (N pdf_map + phase), the escape at phase / (N pdf_map + phase).
    Environment env = viewOf(job.environment);
    env.samples = 3;
    env.withEscapes = true;
    const Vec3 d = normalize(Vec3(0.3f, -0.5f, 0.8f));
    for (uint32_t k = 0; k < 64; ++k) {
        const EnvironmentSample e = env.sample(d, 0.5f, hashToUnit(hashCombine(k, 1u)),
                                               hashToUnit(hashCombine(k, 2u)), 0.9f);
        const float phase = phaseHG(dot(e.toLight, d), 0.5f);
        const float pdfMap = env.map.pdf(env.toMap(e.toLight));
        const float lightWeight = luminance(e.value) * pdfMap / luminance(env.radiance(e.toLight));
        EXPECT_NEAR(lightWeight + env.escapeWeight(e.toLight, phase), 1.0f, 1e-5f);
    }
}

}  // namespace
}  // namespace vdbm
