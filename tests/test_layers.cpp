// The EXR layers (--aov): they sum to RGB, transmittance and depth meet their closed forms, the
// EXR lists them with the camera's matrices, and requests the job cannot give are refused.
#include "cli/image_io.h"
#include "march/depth.h"
#include "tests/cli_fixture.h"
#include "tests/test_util.h"

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfStandardAttributes.h>
#include <ImfStringAttribute.h>
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <string>
#include <vector>

namespace vdbm {
namespace {

/// Every channel of an EXR, by name.
std::map<std::string, std::vector<float>> readChannels(const fs::path& path, Imf::Header* header)
{
    Imf::InputFile file(path.c_str());
    if (header) *header = file.header();
    const Imath::Box2i dw = file.header().dataWindow();
    const int w = dw.max.x - dw.min.x + 1, h = dw.max.y - dw.min.y + 1;
    std::map<std::string, std::vector<float>> out;
    Imf::FrameBuffer fb;
    for (auto it = file.header().channels().begin(); it != file.header().channels().end(); ++it) {
        std::vector<float>& v = out[it.name()];
        v.resize(size_t(w) * h);
        fb.insert(it.name(), Imf::Slice(Imf::FLOAT, (char*)v.data(), sizeof(float),
                                        sizeof(float) * size_t(w)));
    }
    file.setFrameBuffer(fb);
    file.readPixels(dw.min.y, dw.max.y);
    return out;
}

class Layers : public Cli {
protected:
    /// A noise cloud with two named lights, a sky and emission: every kind of light layer.
    fs::path scene(const std::string& extra = "")
    {
        const fs::path p = dir / "scene.json";
        std::ofstream(p) << R"({
  "camera": {"position": [0, 0.2, 4], "lookat": [0, 0, 0], "fov": 40},
  "lights": [
    {"name": "key", "type": "directional", "direction": [0.5, 0.8, 0.3], "intensity": 3},
    {"name": "fill", "type": "point", "position": [-2, 0.5, 2], "color": [1, 0.6, 0.3], "intensity": 4}
  ],
  "environment": {"gradient": {"zenith": [0.2, 0.3, 0.8], "horizon": [0.6, 0.6, 0.7]}},
  "medium": {"sigma_a": [0.8, 1.0, 1.4], "sigma_s": [4, 5, 6], "g": 0.3, "emission": [0.05, 0.02, 0.005]},
  "density": {"type": "noise", "center": [0, 0, 0], "radii": [1, 1, 1], "frequency": 1.5,
              "octaves": 3, "threshold": 0.25, "seed": 5},
  "render": {"resolution": [48, 32], "steps": 64, "shadow_steps": 12)" +
                                extra + R"(}
})";
        return p;
    }
};

TEST_F(Layers, LightLayersSumToRgb)
{
    for (const std::string flags : {"", " --estimator ratio", " --transport path --bounces 3"}) {
        const fs::path exr = dir / "l.exr";
        ASSERT_EQ(
            run("render " + scene().string() + " -o " + exr.string() + " -q --aov lights" + flags),
            0)
            << err;
        const auto ch = readChannels(exr, nullptr);
        for (const char* c : {"R", "G", "B"}) {
            const std::string s(c);
            for (const char* layer : {"light.key.", "light.fill.", "environment.", "emission."})
                ASSERT_EQ(ch.count(layer + s), 1u) << layer << s << flags;
            double worst = 0.0, sum = 0.0, lit = 0.0;
            const std::vector<float>& rgb = ch.at(s);
            for (size_t p = 0; p < rgb.size(); ++p) {
                const double parts = double(ch.at("light.key." + s)[p]) +
                                     ch.at("light.fill." + s)[p] + ch.at("environment." + s)[p] +
                                     ch.at("emission." + s)[p];
                worst = std::max(worst, std::fabs(parts - rgb[p]) / std::max(1e-3, double(rgb[p])));
                sum += rgb[p];
                lit += ch.at("light.key." + s)[p];
            }
            EXPECT_LT(worst, 1e-4) << s << flags;
            EXPECT_GT(lit, 0.01 * sum) << "the key light shows beside the sky" << flags;
        }
    }
}

TEST_F(Layers, TransmittanceIsAlphaPerChannelAndAlbedoFollows)
{
    const fs::path exr = dir / "t.exr";
    ASSERT_EQ(run("render " + scene().string() + " -o " + exr.string() + " -q --aov T,albedo"), 0)
        << err;
    const auto ch = readChannels(exr, nullptr);
    const std::vector<float>&A = ch.at("A"), &R = ch.at("T.R"), &G = ch.at("T.G"),
          &B = ch.at("T.B");
    double spread = 0.0;
    for (size_t p = 0; p < A.size(); ++p) {
        EXPECT_NEAR(A[p], 1.0f - (R[p] + G[p] + B[p]) / 3.0f, 2e-6f) << p;
        // sigma_t is 4.8, 6, 7.4: blue is the most opaque, red the least.
        EXPECT_LE(B[p], G[p] + 1e-6f);
        EXPECT_LE(G[p], R[p] + 1e-6f);
        spread = std::max(spread, double(R[p] - B[p]));
        // albedo: sigma_s / sigma_t times the channel's opacity.
        EXPECT_NEAR(ch.at("albedo.R")[p], 4.0f / 4.8f * (1.0f - R[p]), 1e-6f);
        EXPECT_NEAR(ch.at("albedo.B")[p], 6.0f / 7.4f * (1.0f - B[p]), 1e-6f);
    }
    EXPECT_GT(spread, 0.05) << "the channels' transmittances differ";
}

/// A constant sphere of radius 1 at distance 4, through its centre: the alpha-0.5 depth and
/// the mean depth have closed forms.
TEST(Depth, HomogeneousSphereMatchesItsClosedForm)
{
    for (const float sigma : {0.5f, 2.0f, 20.0f}) {
        RenderJob job;
        job.width = 33, job.height = 33;  // odd: the centre pixel's ray goes through the centre
        job.camera.position = Vec3(0, 0, 4);
        job.camera.lookAt = Vec3(0.0f);
        job.camera.fovDegrees = 30.0f;
        job.lights.clear();
        job.medium.sigmaA = Vec3(sigma);
        job.medium.sigmaS = Vec3(0.0f);
        job.march.steps = 4000;
        const DepthLayers d = renderDepthCpu(test::constantSphere(Vec3(0.0f), 1.0f), job, 1);
        const size_t centre = size_t(16) * 33 + 16;
        const double L = 2.0, a = 3.0, e = std::exp(-sigma * L);
        const double mean = a + 1.0 / sigma - L * e / (1.0 - e);
        EXPECT_NEAR(d.mean[centre], mean, 1e-3 * mean) << sigma;
        if (sigma * L > std::log(2.0)) {
            EXPECT_NEAR(d.z[centre], a + std::log(2.0) / sigma, 1e-3) << sigma;
        } else {
            EXPECT_TRUE(std::isinf(d.z[centre])) << "alpha stays below 0.5 at sigma " << sigma;
        }
        EXPECT_TRUE(std::isinf(d.z[0]) && std::isinf(d.mean[0])) << "a corner misses the sphere";
    }
}

TEST_F(Layers, ExrListsTheLayersAndTheCamera)
{
    const fs::path exr = dir / "a.exr", stats = dir / "s.json";
    ASSERT_EQ(run("render " + scene().string() + " -o " + exr.string() +
                  " -q --aov all --stats-json " + stats.string()),
              0)
        << err;
    Imf::Header header;
    const auto ch = readChannels(exr, &header);
    for (const char* name : {"R", "A", "T.G", "depth.Z", "depth.mean", "light.key.B",
                             "light.fill.R", "environment.G", "emission.R", "albedo.G"})
        EXPECT_EQ(ch.count(name), 1u) << name;
    EXPECT_EQ(ch.count("direct.R"), 0u) << "single scattering has no direct/indirect split";
    ASSERT_TRUE(Imf::hasWorldToCamera(header));
    ASSERT_TRUE(Imf::hasWorldToNDC(header));
    const Imath::M44f toCamera = Imf::worldToCamera(header), toNdc = Imf::worldToNDC(header);
    const Imath::V3f eye = Imath::V3f(0, 0.2f, 4) * toCamera;
    EXPECT_NEAR(eye.length(), 0.0f, 1e-5f);
    const Imath::V3f target = Imath::V3f(0, 0, 0) * toCamera;  // in front: down -z
    EXPECT_NEAR(target.x, 0.0f, 1e-5f);
    EXPECT_NEAR(target.y, 0.0f, 1e-5f);
    EXPECT_NEAR(target.z, -std::sqrt(16.04f), 1e-4f);
    Imath::V3f ndc;
    toNdc.multVecMatrix(Imath::V3f(0, 0, 0), ndc);  // divides by w
    EXPECT_NEAR(ndc.x, 0.0f, 1e-5f);
    EXPECT_NEAR(ndc.y, 0.0f, 1e-5f);
    // A point on the frame's right edge at the target's depth (fov 40, horizontal): NDC x = 1.
    const Imath::V3f forward = (Imath::V3f(0, 0, 0) - Imath::V3f(0, 0.2f, 4)).normalized();
    const Imath::V3f right = forward.cross(Imath::V3f(0, 1, 0)).normalized();
    const Imath::V3f edge = right * (std::sqrt(16.04f) * std::tan(20.0f * float(M_PI) / 180.0f));
    toNdc.multVecMatrix(edge, ndc);
    EXPECT_NEAR(ndc.x, 1.0f, 1e-4f);
    EXPECT_NEAR(ndc.y, 0.0f, 1e-5f);
    const auto* transport = header.findTypedAttribute<Imf::StringAttribute>("vdbmarch/transport");
    ASSERT_NE(transport, nullptr);
    EXPECT_EQ(transport->value(), "single");
    const auto* lights = header.findTypedAttribute<Imf::StringAttribute>("vdbmarch/lights");
    ASSERT_NE(lights, nullptr);
    EXPECT_EQ(lights->value(), "key,fill");
    std::ifstream in(stats);
    const std::string json((std::istreambuf_iterator<char>(in)), {});
    EXPECT_NE(json.find("\"layer_seconds\""), std::string::npos);
    EXPECT_NE(json.find("\"light.key.R\""), std::string::npos);
}

TEST_F(Layers, PathsSplitDirectFromIndirect)
{
    const fs::path exr = dir / "p.exr";
    ASSERT_EQ(run("render " + scene().string() + " -o " + exr.string() +
                  " -q --transport path --bounces 8 --spp 4 --aov direct,indirect"),
              0)
        << err;
    const auto ch = readChannels(exr, nullptr);
    double direct = 0.0, indirect = 0.0, rgb = 0.0;
    for (size_t p = 0; p < ch.at("R").size(); ++p) {
        direct += ch.at("direct.G")[p];
        indirect += ch.at("indirect.G")[p];
        rgb += ch.at("G")[p];
        EXPECT_NEAR(ch.at("direct.G")[p] + ch.at("indirect.G")[p], ch.at("G")[p], 1e-5f);
    }
    // Albedo about 0.83 at an optical depth of several: light scattered more than once is a
    // good part of the image, and less than all of it.
    EXPECT_GT(indirect, 0.1 * rgb);
    EXPECT_GT(direct, 0.1 * rgb);
}

TEST_F(Layers, RequestsTheJobCannotGiveAreRefused)
{
    const fs::path exr = dir / "x.exr";
    EXPECT_EQ(run("render " + scene().string() + " -o " + exr.string() + " -q --aov T,bogus"), 1);
    EXPECT_NE(err.find("--aov: unknown layer 'bogus'"), std::string::npos) << err;
    EXPECT_EQ(run("render " + scene().string() + " -o " + exr.string() + " -q --aov direct"), 1);
    EXPECT_NE(err.find("--aov direct: "), std::string::npos) << err;
    EXPECT_EQ(run("render " + scene().string() + " -o " + exr.string() + " -q --aov T,"), 1);
    EXPECT_FALSE(fs::exists(exr));
    // Two lights of one name.
    const fs::path twice = dir / "twice.json";
    std::ofstream(twice) << R"({"lights": [{"name": "a", "direction": [0, 1, 0]},
                                           {"name": "a", "direction": [1, 0, 0]}],
                               "density": {"type": "sphere", "radius": 1}})";
    EXPECT_EQ(run("render " + twice.string() + " -o " + exr.string() + " -q"), 1);
    EXPECT_NE(err.find("lights[1].name: another light has the name 'a'"), std::string::npos) << err;
}

}  // namespace
}  // namespace vdbm
