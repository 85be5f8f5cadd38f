// The vdbmarch executable end to end: it renders, writes a sane EXR, and fails cleanly.
#include "cli/image_io.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace vdbm {
namespace {

namespace fs = std::filesystem;

class Cli : public ::testing::Test {
protected:
    void SetUp() override
    {
        dir = fs::temp_directory_path() /
              ("vdbmarch-cli-" + std::to_string(::getpid()) + "-" +
               ::testing::UnitTest::GetInstance()->current_test_info()->name());
        fs::remove_all(dir);
        fs::create_directories(dir);
    }
    void TearDown() override { fs::remove_all(dir); }

    /// Runs vdbmarch with `args`; returns its exit status, with stderr in `err`.
    int run(const std::string& args)
    {
        const fs::path errFile = dir / "stderr.txt";
        const std::string cmd =
            std::string(VDBMARCH_EXE) + " " + args + " 2>" + errFile.string() + " >/dev/null";
        const int status = std::system(cmd.c_str());
        std::ifstream in(errFile);
        err.assign(std::istreambuf_iterator<char>(in), {});
        return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    }
    std::string data(const char* rel) const { return std::string(VDBMARCH_DATA) + "/" + rel; }
    std::string leftovers() const
    {
        std::string names;
        for (const auto& e : fs::directory_iterator(dir))
            if (e.path().filename() != "stderr.txt" && e.path().extension() != ".json")
                names += e.path().filename().string() + " ";
        return names;
    }

    fs::path dir;
    std::string err;
};

TEST_F(Cli, RendersTheDefaultSceneToASaneExr)
{
    const fs::path exr = dir / "cloud.exr", stats = dir / "stats.json";
    ASSERT_EQ(
        run("render " + data("scenes/cloud.json") + " -o " + exr.string() +
            " --res 64x36 --steps 48 --shadow-steps 8 --quiet --stats-json " + stats.string()),
        0)
        << err;
    const Image image = readExr(exr.string());
    ASSERT_EQ(image.width, 64);
    ASSERT_EQ(image.height, 36);
    double sum = 0.0, alpha = 0.0;
    for (size_t i = 0; i < image.rgba.size(); ++i) {
        ASSERT_TRUE(std::isfinite(image.rgba[i])) << "pixel value " << i;
        if (i % 4 == 3) {
            ASSERT_GE(image.rgba[i], 0.0f);
            ASSERT_LE(image.rgba[i], 1.0f);
            alpha += image.rgba[i];
        } else {
            sum += image.rgba[i];
        }
    }
    const double pixels = 64.0 * 36.0;
    EXPECT_GT(sum / (3 * pixels), 0.01) << "the cloud is black";
    EXPECT_GT(alpha / pixels, 0.05) << "the cloud is missing";
    EXPECT_LT(alpha / pixels, 0.95) << "the cloud fills the frame";

    std::ifstream in(stats);
    const auto j = nlohmann::json::parse(in);
    EXPECT_EQ(j["backend"], "cpu");
    EXPECT_EQ(j["resolution"][0], 64);
    EXPECT_GT(j["density_samples"].get<double>(), 64.0 * 36.0);
    EXPECT_GT(j["samples_per_second"].get<double>(), 0.0);
}

TEST_F(Cli, BadSceneExitsNonZeroAndWritesNothing)
{
    const fs::path scene = dir / "bad.json", exr = dir / "out.exr";
    std::ofstream(scene)
        << R"({"density": {"type": "sphere", "radius": 1}, "lights": [{"intensity": "x"}]})";
    EXPECT_NE(run("render " + scene.string() + " -o " + exr.string()), 0);
    EXPECT_NE(err.find("bad.json: lights[0].intensity: expected a number"), std::string::npos)
        << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
    EXPECT_EQ(leftovers(), "");
}

TEST_F(Cli, MissingSceneAndBadFlagsFail)
{
    const fs::path exr = dir / "out.exr";
    EXPECT_NE(run("render " + (dir / "none.json").string() + " -o " + exr.string()), 0);
    EXPECT_NE(err.find("none.json: cannot open the file"), std::string::npos) << err;
    EXPECT_NE(run("render " + data("scenes/cloud.json") + " -o " + exr.string() + " --res 10by10"),
              0);
    EXPECT_NE(err.find("--res"), std::string::npos) << err;
    EXPECT_NE(
        run("render " + data("scenes/cloud.json") + " -o " + exr.string() + " --attenuation fast"),
        0);
    EXPECT_NE(run("render " + data("scenes/cloud.json") + " -o " +
                  (dir / "no/such/dir/out.exr").string() + " --res 4x4 -q"),
              0);
    EXPECT_NE(err.find("does not exist"), std::string::npos) << err;
    EXPECT_EQ(leftovers(), "");
}

TEST_F(Cli, VersionAndHelp)
{
    EXPECT_EQ(run("--version"), 0);
    EXPECT_EQ(run("render --help"), 0);
}

TEST_F(Cli, PreviewPngIsWritten)
{
    const fs::path exr = dir / "c.exr", png = dir / "c.png";
    if (!pngSupported()) GTEST_SKIP() << "built without OpenImageIO";
    ASSERT_EQ(run("render " + data("scenes/cutout.json") + " -o " + exr.string() + " --png " +
                  png.string() + " --res 32x18 --steps 32 -q"),
              0)
        << err;
    EXPECT_GT(fs::file_size(png), 100u);
}

// The sweep renders a reference and every (steps x attenuation x jitter) run, and its error
// falls as the steps grow; the attenuation microbenchmark writes its table; bad lists fail.
TEST_F(Cli, SweepAndAttenuationBench)
{
    const std::string out = (dir / "sweep").string();
    ASSERT_EQ(run("sweep " + data("scenes/cloud.json") + " --res 48x27 --steps 4,16,64 "
                  "--attenuation optical-depth,powf --jitter off --out " + out + " -q"),
              0)
        << err;
    std::ifstream csv(out + "/sweep.csv");
    std::string line;
    std::getline(csv, line);
    EXPECT_EQ(line.rfind("steps,shadow_steps,attenuation,", 0), 0u) << line;
    std::map<std::string, std::vector<double>> rmse;  // per variant, in step order
    int rows = 0;
    while (std::getline(csv, line)) {
        std::stringstream ss(line);
        std::string f[10];
        for (std::string& x : f) std::getline(ss, x, ',');
        rmse[f[2]].push_back(std::stod(f[6]));
        ++rows;
    }
    EXPECT_EQ(rows, 6);
    for (const auto& [variant, e] : rmse) {
        ASSERT_EQ(e.size(), 3u) << variant;
        EXPECT_GT(e[0], e[1]) << variant;
        EXPECT_GT(e[1], e[2]) << variant;
    }
    EXPECT_NE(run("sweep " + data("scenes/cloud.json") + " --steps 4,x --out " + out), 0);
    EXPECT_NE(err.find("--steps: 'x' is not a step count"), std::string::npos) << err;
    EXPECT_NE(run("sweep " + data("scenes/cloud.json") + " --attenuation nope --out " + out), 0);

    const std::string bench = (dir / "bench").string();
    ASSERT_EQ(run("bench attenuation --quick --out " + bench), 0) << err;
    EXPECT_TRUE(fs::exists(bench + "/attenuation.csv"));
    EXPECT_TRUE(fs::exists(bench + "/attenuation.md"));
}

}  // namespace
}  // namespace vdbm
