// The vdbmarch executable end to end: it renders, writes a sane EXR, and fails cleanly.
#include "cli/image_io.h"
#include "cli/scene.h"
#include "cli/work_estimate.h"
#include "tests/cli_fixture.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <png.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

// Whether AddressSanitizer is on (gcc says so with a macro, clang with __has_feature).
#if defined(__SANITIZE_ADDRESS__)
#define VDBM_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define VDBM_ASAN 1
#endif
#endif
#ifndef VDBM_ASAN
#define VDBM_ASAN 0
#endif

namespace vdbm {
namespace {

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
    EXPECT_GE(j["load_seconds"].get<double>(), 0.0);
    EXPECT_GE(j["write_seconds"].get<double>(), 0.0);
    EXPECT_GT(j["peak_host_bytes"].get<double>(), 1e6);
    EXPECT_FALSE(j.contains("load")) << "a procedural scene loads no grid";
}

/// A grid's load is reported phase by phase: a .vdb is validated in a child, read, sanitized,
/// converted and its tables built, each phase timed and the phases within the whole load; the
/// sizes of the file, the NanoVDB grid and its tables are given. A .nvdb is read, its checksum
/// validated, and not converted.
TEST_F(Cli, StatsReportTheGridsLoadPhaseByPhase)
{
    const fs::path nvdb = dir / "cloud.nvdb";
    ASSERT_EQ(run("convert " + data("grids/cloud.vdb") + " " + nvdb.string()), 0) << err;
    for (const std::string& grid : {data("grids/cloud.vdb"), nvdb.string()}) {
        const fs::path exr = dir / "grid.exr", stats = dir / "grid.json";
        ASSERT_EQ(
            run("render " + grid + " -o " + exr.string() +
                " --res 16x9 --steps 16 --shadow-steps 4 --quiet --stats-json " + stats.string()),
            0)
            << err;
        std::ifstream in(stats);
        const auto j = nlohmann::json::parse(in);
        ASSERT_TRUE(j.contains("load")) << grid;
        const auto& load = j["load"];
        const bool openVdb = grid.size() > 4 && grid.substr(grid.size() - 4) == ".vdb";
        double phases = 0.0;
        for (const char* k : {"validate_seconds", "read_seconds", "sanitize_seconds",
                              "convert_seconds", "tables_seconds"}) {
            ASSERT_GE(load[k].get<double>(), 0.0) << grid << " " << k;
            phases += load[k].get<double>();
        }
        EXPECT_LE(phases, j["load_seconds"].get<double>()) << grid;
        EXPECT_GT(load["read_seconds"].get<double>(), 0.0) << grid;
        EXPECT_GT(load["tables_seconds"].get<double>(), 0.0) << grid;
        EXPECT_GT(load["validate_seconds"].get<double>(), 0.0) << grid;
        EXPECT_EQ(load["convert_seconds"].get<double>() > 0.0, openVdb) << grid;
        EXPECT_EQ(load["file_bytes"].get<uint64_t>(), fs::file_size(grid)) << grid;
        EXPECT_GT(load["grid_bytes"].get<uint64_t>(), 1u << 20) << grid;
        EXPECT_GT(load["majorant_bytes"].get<uint64_t>(), 0u) << grid;
        // A frame of 16 x 9 x 16 x 5 samples at most does not pay for the brick table; one of
        // 64 x 36 x 16 x 5 does (over 32 samples per leaf: cli/run.cpp, brickTablePays).
        EXPECT_EQ(load["brick_bytes"].get<uint64_t>(), 0u) << grid;
        ASSERT_EQ(
            run("render " + grid + " -o " + exr.string() +
                " --res 64x36 --steps 16 --shadow-steps 4 --quiet --stats-json " + stats.string()),
            0)
            << err;
        std::ifstream larger(stats);
        const auto k = nlohmann::json::parse(larger);
        EXPECT_GT(k["load"]["brick_bytes"].get<uint64_t>(),
                  k["load"]["majorant_bytes"].get<uint64_t>())
            << grid;
        EXPECT_LE(k["load"]["tables_seconds"].get<double>(), k["load_seconds"].get<double>())
            << grid;
    }
}

/// A sequence: the frame number fills the grid files' and the outputs' patterns; a broken frame
/// in the middle fails with its file named while the others render; --resume keeps complete
/// frames and renders only the rest; a STEP takes every STEP-th frame; a scene's grid file may
/// hold the pattern; bad ranges and outputs without a pattern are refused before any frame.
TEST_F(Cli, FrameSequencesRenderEveryFrameAndResume)
{
    for (int f = 1; f <= 4; ++f) {
        char name[32];
        std::snprintf(name, sizeof name, "f.%02d.vdb", f);
        ASSERT_EQ(run("bake " + data("scenes/cloud.json") + " " + (dir / name).string() +
                      " --voxel-size 0.08 -q"),
                  0)
            << err;
    }
    fs::copy_file(dir / "f.03.vdb", dir / "good.vdb");
    {
        std::ifstream in(dir / "good.vdb", std::ios::binary);
        std::string bytes(std::istreambuf_iterator<char>(in), {});
        std::ofstream(dir / "f.03.vdb", std::ios::binary) << bytes.substr(0, bytes.size() / 3);
    }
    const std::string grids = (dir / "f.%02d.vdb").string(), outs = (dir / "o.%02d.exr").string();
    const std::string common = " -o " + outs + " --res 16x9 --steps 16 --shadow-steps 4";
    EXPECT_EQ(run("render " + grids + " --frames 1-4" + common), 1);
    for (int f : {1, 2, 4}) EXPECT_TRUE(fs::exists(dir / ("o.0" + std::to_string(f) + ".exr")));
    EXPECT_FALSE(fs::exists(dir / "o.03.exr"));
    EXPECT_NE(err.find("frame 3: " + (dir / "f.03.vdb").string() + ": truncated or corrupt"),
              std::string::npos)
        << err;
    EXPECT_NE(err.find("4 frames: 3 rendered, 0 kept (complete), 1 failed (3)"), std::string::npos)
        << err;
    // Each frame loaded only after the one before was written: the same frames, the same failure.
    const std::string serial = " -o " + (dir / "n.%02d.exr").string() +
                               " --res 16x9 --steps 16 "
                               "--shadow-steps 4 --no-load-ahead";
    EXPECT_EQ(run("render " + grids + " --frames 1-4" + serial), 1);
    EXPECT_NE(err.find("4 frames: 3 rendered, 0 kept (complete), 1 failed (3)"), std::string::npos)
        << err;
    for (const char* f : {"01", "02", "04"})
        EXPECT_EQ(readExr((dir / ("n." + std::string(f) + ".exr")).string()).rgba,
                  readExr((dir / ("o." + std::string(f) + ".exr")).string()).rgba)
            << "frame " << f;

    fs::copy_file(dir / "good.vdb", dir / "f.03.vdb", fs::copy_options::overwrite_existing);
    const auto written = fs::last_write_time(dir / "o.01.exr");
    EXPECT_EQ(run("render " + grids + " --frames 1-4 --resume" + common), 0) << err;
    EXPECT_NE(err.find("4 frames: 1 rendered, 3 kept (complete), 0 failed"), std::string::npos)
        << err;
    EXPECT_TRUE(fs::exists(dir / "o.03.exr"));
    EXPECT_EQ(fs::last_write_time(dir / "o.01.exr"), written) << "a kept frame was rendered again";

    // Every second frame, from a scene whose grid file holds the pattern.
    const fs::path scene = dir / "seq.json";
    std::ofstream(scene) << R"({"density": {"type": "grid", "file": "f.%02d.vdb"}})";
    const std::string stepOuts = (dir / "s.%d.exr").string();
    EXPECT_EQ(run("render " + scene.string() + " --frames 1-4:2 -o " + stepOuts +
                  " --res 16x9 --steps 16"),
              0)
        << err;
    EXPECT_TRUE(fs::exists(dir / "s.1.exr"));
    EXPECT_FALSE(fs::exists(dir / "s.2.exr"));
    EXPECT_TRUE(fs::exists(dir / "s.3.exr"));
    EXPECT_NE(err.find("2 frames: 2 rendered"), std::string::npos) << err;

    for (const char* frames : {"4-1", "1-4:0", "-2", "1-x", "a"}) {
        EXPECT_NE(run("render " + grids + " --frames " + std::string(frames) + common), 0)
            << frames;
        EXPECT_NE(err.find("is not a frame range"), std::string::npos) << frames << ": " << err;
    }
    EXPECT_NE(run("render " + grids + " --frames 1-4 -o " + (dir / "one.exr").string()), 0);
    EXPECT_NE(err.find("a sequence's outputs need a frame number pattern"), std::string::npos)
        << err;
    EXPECT_FALSE(fs::exists(dir / "one.exr"));
}

/// A NanoVDB file that holds only its magic number has no grids: `info` says so and fails; a
/// --grid given with a scene (which names its grids itself) is refused, not ignored.
TEST_F(Cli, InfoOfAnEmptyNanoVdbAndGridFlagOnASceneFail)
{
    const fs::path magic = dir / "magic.nvdb";
    std::ofstream(magic, std::ios::binary) << "NanoVDB0";
    EXPECT_NE(run("info " + magic.string()), 0);
    EXPECT_NE(err.find("magic.nvdb: the file holds no grids"), std::string::npos) << err;
    const fs::path exr = dir / "out.exr";
    EXPECT_NE(run("render " + data("scenes/cloud.json") + " -o " + exr.string() +
                  " --res 8x8 --grid density"),
              0);
    EXPECT_NE(err.find("cloud.json: --grid picks a grid of a .vdb or .nvdb input"),
              std::string::npos)
        << err;
    EXPECT_FALSE(fs::exists(exr));
}

/// Numeric flags refuse NaN and infinities (ranges alone let NaN through), naming the flag,
/// and write nothing.
TEST_F(Cli, NumericFlagsRefuseNanAndInfinity)
{
    const fs::path exr = dir / "out.exr";
    for (const char* flag : {"--fov", "--frame", "--exposure", "--cutoff", "--roulette",
                             "--shadow-roulette", "--min-density", "--step-depth", "--step-voxels"})
        for (const char* value : {"nan", "inf", "-inf", "1e400"}) {
            EXPECT_NE(run("render " + data("scenes/cloud.json") + " -o " + exr.string() +
                          " --res 8x8 " + flag + " " + value),
                      0)
                << flag << " " << value;
            EXPECT_NE(err.find(std::string(flag) + ": '" + value + "' is not a finite number"),
                      std::string::npos)
                << flag << " " << value << ": " << err;
            EXPECT_FALSE(fs::exists(exr)) << flag << " " << value;
        }
    // Ranges are stated as a reader writes them, not with a double's every digit.
    EXPECT_EQ(
        run("render " + data("scenes/cloud.json") + " -o " + exr.string() + " --min-density -1"),
        105);
    EXPECT_NE(err.find("--min-density: '-1' is not in [0, 1e+30]"), std::string::npos) << err;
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
    EXPECT_NE(
        run("render " + data("scenes/cloud.json") + " -o " + exr.string() + " --min-density -1"),
        0);
    EXPECT_NE(err.find("--min-density"), std::string::npos) << err;
    // Delta tracking on the cloud's coloured medium: refused naming the scene, no output.
    EXPECT_NE(run("render " + data("scenes/cloud.json") + " -o " + exr.string() +
                  " --res 4x4 --estimator delta"),
              0);
    EXPECT_NE(err.find("cloud.json: delta tracking needs a grey medium"), std::string::npos) << err;
    EXPECT_NE(
        run("render " + data("scenes/cloud.json") + " -o " + exr.string() + " --estimator guess"),
        0);
    EXPECT_NE(run("render " + data("scenes/cloud.json") + " -o " + exr.string() +
                  " --res 4x4 --shadow-strategy per-step --step-lanes 5"),
              0);
    EXPECT_NE(err.find("--step-lanes"), std::string::npos) << err;
    EXPECT_NE(run("render " + data("scenes/cloud.json") + " -o " + exr.string() +
                  " --res 4x4 --shadow-strategy splits"),
              0);
    EXPECT_NE(err.find("--shadow-strategy"), std::string::npos) << err;
    EXPECT_EQ(leftovers(), "");
    // Per-step is a CUDA strategy: the CPU backend takes the flag and renders as ever.
    EXPECT_EQ(run("render " + data("scenes/cloud.json") + " -o " + exr.string() +
                  " --res 4x4 --backend cpu --shadow-strategy per-step --step-lanes 4"),
              0)
        << err;
    EXPECT_TRUE(fs::exists(exr));
    fs::remove(exr);
}

/// Every output is checked before the scene is even read, and a run that fails on one output
/// publishes none: the EXR of a render whose PNG cannot be written is not left behind.
TEST_F(Cli, OutputsAreCheckedBeforeAnyWorkAndPublishedTogether)
{
    const std::string exr = (dir / "out.exr").string();
    const std::string render = "render " + data("scenes/cloud.json") + " --res 8x8 -q -o ";
    // Checked before the input: a missing scene is not what is reported.
    EXPECT_EQ(run("render " + (dir / "none.json").string() + " -o " + exr + " --png " +
                  (dir / "no/such/x.png").string()),
              1);
    EXPECT_NE(err.find("x.png: folder " + (dir / "no/such").string() + " does not exist"),
              std::string::npos)
        << err;
    fs::create_directories(dir / "sub");
    const std::vector<std::pair<std::string, std::string>> cases = {
        {exr + " --png " + (dir / "sub").string(), "sub: is a folder, not a file"},
        {exr + " --stats-json " + (dir / "none/s.json").string(), "none does not exist"},
        {"''", "--output: the file name is empty"},
        {exr + " --png " + exr, "out.exr: given for two outputs"},
    };
    for (const auto& [args, message] : cases) {
        EXPECT_EQ(run(render + args), 1) << args;
        EXPECT_NE(err.find(message), std::string::npos) << args << ": " << err;
        EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
        EXPECT_EQ(leftovers(), "sub ") << args;
    }
    // A temporary left by a run killed outright (no such process) is removed by the next.
    std::ofstream(dir / ".out.tmp999999999.exr") << "stale";
    ASSERT_EQ(run(render + exr + " --png " + (dir / "out.png").string()), 0) << err;
    EXPECT_EQ(leftovers(), "out.exr out.png sub ");
}

/// Work past the estimate's limits is refused before anything is allocated or rendered, with the
/// estimate and the flag that allows it.
TEST_F(Cli, AbsurdWorkIsRefusedNamingTheEstimate)
{
    const std::string render =
        "render " + data("scenes/cloud.json") + " -q -o " + (dir / "out.exr").string() + " ";
    EXPECT_EQ(run(render + "--res 30000x30000"), 1);
    EXPECT_NE(err.find("cloud.json: a 30000x30000 frame takes 13.4 GiB of RGBA floats (over 8 "
                       "GiB): lower the resolution, or pass --force"),
              std::string::npos)
        << err;
    EXPECT_EQ(run(render + "--res 64x36 --shadow-steps 100000000"), 1);
    EXPECT_NE(err.find("cloud.json: up to 7.4e+13 density samples (64x36 pixels x 1 spp x 160 "
                       "steps x (1 + 2e+08 shadow samples per step)), over the limit of 1e+13"),
              std::string::npos)
        << err;
    EXPECT_NE(err.find("or pass --force"), std::string::npos) << err;
    const fs::path scene = dir / "fine.json";
    std::ofstream(scene) << R"({"density": {"type": "sphere", "radius": 1},
        "lights": [{"type": "directional", "direction": [0, 1, 0]}],
        "render": {"resolution": [64, 36], "step_size": 1e-9}})";
    EXPECT_EQ(run("render " + scene.string() + " -q -o " + (dir / "out.exr").string()), 1);
    EXPECT_NE(err.find("fine.json: up to "), std::string::npos) << err;
    EXPECT_EQ(leftovers(), "");
}

/// The estimate counts every primary step and, from each, every light's shadow ray, by the
/// estimator's rule; large work passes with a warning, absurd work is refused unless forced.
TEST(WorkEstimate, CountsEveryStepsShadowRaysByTheEstimatorsRule)
{
    Scene scene = parseScene(R"({"density": {"type": "sphere", "radius": 1, "density": 2},
        "medium": {"sigma_a": 1, "sigma_s": [2, 3, 4]},
        "lights": [{"type": "directional", "direction": [0, 1, 0]},
                   {"type": "point", "position": [0, 3, 0]}],
        "render": {"resolution": [10, 20], "steps": 128, "shadow_steps": 32, "spp": 2}})",
                             "w.json");
    RenderJob& job = scene.job;
    WorkEstimate w = estimateWork(scene.density, job);
    EXPECT_EQ(w.frameBytes, 10u * 20u * 16u);
    EXPECT_EQ(w.samplesPerRay, 128.0);
    EXPECT_EQ(w.shadowSamplesPerStep, 2.0 * 32.0);
    EXPECT_EQ(w.samples, 10.0 * 20.0 * 2.0 * 128.0 * (1.0 + 64.0));
    const double diagonal = 2.0 * std::sqrt(3.0);
    job.march.stepSize = 0.01f;
    job.march.shadowStepSize = 0.1f;
    w = estimateWork(scene.density, job);
    EXPECT_EQ(w.samplesPerRay, std::ceil(diagonal / 0.01f));
    EXPECT_EQ(w.shadowSamplesPerStep, 2.0 * std::ceil(diagonal / 0.1f));
    // Tracking: the box's largest optical depth (sigma_t 5 x density 2 x the diagonal).
    job.march.estimator = Estimator::Ratio;
    w = estimateWork(scene.density, job);
    EXPECT_EQ(w.samplesPerRay, std::ceil(10.0 * diagonal) + 1.0);
    job.march.estimator = Estimator::Adaptive;
    job.march.stepDepth = 0.5f;
    EXPECT_EQ(estimateWork(scene.density, job).samplesPerRay, std::ceil(20.0 * diagonal) + 1.0);
    job.march.shadowSteps = 0, job.march.shadowStepSize = 0.0f;
    EXPECT_EQ(estimateWork(scene.density, job).shadowSamplesPerStep, 0.0);

    WorkEstimate large;
    large.samples = 2 * kLargeSamples;
    large.frameBytes = 2 * kLargeFrameBytes;
    EXPECT_EQ(checkWork(large, job, false).size(), 2u);
    WorkEstimate absurd = large;
    absurd.samples = 2 * kMaxSamples;
    EXPECT_THROW(checkWork(absurd, job, false), std::invalid_argument);
    EXPECT_EQ(checkWork(absurd, job, true).size(), 2u);
    absurd = large;
    absurd.frameBytes = 2 * kMaxFrameBytes;
    EXPECT_THROW(checkWork(absurd, job, false), std::invalid_argument);
    EXPECT_EQ(checkWork(WorkEstimate{}, job, false).size(), 0u);
}

/// A CUDA render's device memory is estimated from what the device would hold of each grid (its
/// majorant cells, and its brick table or else its tree) and the frame; the tables' sizes agree
/// with what loading counted, and a device one byte short is refused stating both.
TEST(WorkEstimate, CountsTheDeviceMemoryOfGridsTablesAndFrame)
{
    Scene scene = loadScene(std::string(VDBMARCH_DATA) + "/scenes/cloud_grid.json");
    ASSERT_TRUE(scene.grid);
    const LoadPhases& p = scene.grid->phases;
    ASSERT_NE(scene.density.grid.bricks.cells, nullptr);
    EXPECT_EQ(deviceBytes(scene.density.grid), p.majorantBytes + p.brickBytes);
    const WorkEstimate w = estimateWork(scene.density, scene.job);
    EXPECT_EQ(w.deviceGridBytes, p.majorantBytes + p.brickBytes);
    EXPECT_EQ(w.deviceBytes, w.deviceGridBytes + w.frameBytes);
    EXPECT_EQ(deviceMemoryShortfall(w, w.deviceBytes), "");
    const std::string shortfall = deviceMemoryShortfall(w, w.deviceBytes - 1);
    EXPECT_NE(shortfall.find("GiB of device memory (grids and their tables "), std::string::npos)
        << shortfall;
    EXPECT_NE(shortfall.find("GiB free"), std::string::npos) << shortfall;
    // Without a brick table the device holds the tree instead.
    GridField tree = scene.density.grid;
    tree.bricks.cells = nullptr;
    EXPECT_EQ(deviceBytes(tree), p.majorantBytes + p.gridBytes);
    // An emission grid is uploaded beside the density.
    Scene fire = loadScene(std::string(VDBMARCH_DATA) + "/scenes/fire_grid.json");
    ASSERT_TRUE(fire.job.emitter.source.hasGrid);
    EXPECT_EQ(estimateWork(fire.density, fire.job).deviceGridBytes,
              deviceBytes(fire.density.grid) + deviceBytes(fire.job.emitter.source.grid));
}

/// A frame the host cannot hold (forced past the work estimate's limit) fails naming the scene
/// and the frame's size, not with "std::bad_alloc", and writes nothing. The process's address space
/// is capped (ulimit -v, 3 GB) so that what fails does not depend on the machine's memory; a small
/// frame renders under the same cap.
TEST_F(Cli, FrameTooLargeForHostMemoryFailsNamingItsSize)
{
#if VDBM_ASAN
    GTEST_SKIP() << "AddressSanitizer reserves terabytes of address space: ulimit -v cannot cap "
                    "a process under it";
#endif
    const fs::path exr = dir / "out.exr";
    const std::string cap = "ulimit -v 3000000; ";
    EXPECT_NE(run("render " + data("scenes/cloud.json") + " -o " + exr.string() +
                      " --res 30000x20000 --backend cpu --force",
                  cap),
              0);
    EXPECT_NE(err.find("cloud.json: out of host memory rendering 30000x20000 (its RGBA floats "
                       "alone take 8.9 GiB)"),
              std::string::npos)
        << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 3) << err;  // and two warnings
    EXPECT_NE(
        err.find("warning: " + data("scenes/cloud.json") + ": the 30000x20000 frame takes 8.9 GiB"),
        std::string::npos)
        << err;
    EXPECT_EQ(leftovers(), "");
    EXPECT_EQ(run("render " + data("scenes/cloud.json") + " -o " + exr.string() +
                      " --res 8x8 --backend cpu -q",
                  cap),
              0)
        << err;
    EXPECT_TRUE(fs::exists(exr));
}

/// Every estimator renders from the command line and says which ran in its statistics.
TEST_F(Cli, EstimatorsRenderAndAreReported)
{
    for (const std::string e : {"march", "adaptive", "ratio"}) {
        const fs::path exr = dir / (e + ".exr"), stats = dir / (e + ".json");
        ASSERT_EQ(run("render " + data("scenes/cloud_grid.json") + " -o " + exr.string() +
                      " --res 32x18 --step-depth 0.5 --quiet --estimator " + e + " --stats-json " +
                      stats.string()),
                  0)
            << err;
        std::ifstream in(stats);
        const nlohmann::json j = nlohmann::json::parse(in);
        EXPECT_EQ(j["estimator"], e);
        EXPECT_GT(j["density_samples"].get<double>(), 0.0) << e;
        EXPECT_EQ(j["attenuation"], e == "ratio" ? "none" : "optical-depth");
        EXPECT_TRUE(fs::exists(exr));
    }
}

TEST_F(Cli, TransportsRenderAndAreReported)
{
    struct Case {
        std::string flags, transport, term;
    };
    for (const Case& c :
         {Case{"--bounces 8 --env 0.3,0.5,1", "path", "environment"},
          Case{"--transport path --spp 2", "path", "in-scattering"},
          Case{"--ms-approx octaves=3,a=0.4", "octaves", "multiple-scattering-octaves"},
          Case{"--transport auto", "path", "multiple-scattering"}}) {
        const fs::path exr = dir / (c.transport + ".exr"), stats = dir / (c.transport + ".json");
        ASSERT_EQ(run("render " + data("scenes/cloud_grid.json") + " -o " + exr.string() +
                      " --res 32x18 --quiet " + c.flags + " --stats-json " + stats.string()),
                  0)
            << c.flags << ": " << err;
        std::ifstream in(stats);
        const nlohmann::json j = nlohmann::json::parse(in);
        EXPECT_EQ(j["transport"], c.transport) << c.flags;
        const auto& terms = j["terms"];
        EXPECT_NE(std::find(terms.begin(), terms.end(), c.term), terms.end()) << c.flags;
        if (c.transport == "octaves") {
            EXPECT_EQ(j["octaves"]["count"], 3);
        }
        if (c.transport == "path") {
            EXPECT_EQ(j["estimator"], "path");
        }
        if (c.flags == "--transport auto") {
            EXPECT_EQ(j["transport_auto"].get<std::string>().rfind("path (", 0), 0u);
        }
    }
    // Passes: the stats say how many samples were taken, and the noise reached.
    const fs::path stats = dir / "passes.json";
    ASSERT_EQ(
        run("render " + data("scenes/cloud_grid_sky.json") + " -o " + (dir / "p.exr").string() +
            " --res 16x9 --spp 4 --progress --stats-json " + stats.string()),
        0)
        << err;
    EXPECT_NE(err.find("4/4 spp, noise "), std::string::npos) << err;
    {
        std::ifstream in(stats);
        const nlohmann::json j = nlohmann::json::parse(in);
        EXPECT_EQ(j["spp"], 4);
        EXPECT_GT(j["relative_noise"].get<double>(), 0.0);
    }
    ASSERT_EQ(
        run("render " + data("scenes/cloud_grid_sky.json") + " -o " + (dir / "p.exr").string() +
            " --res 16x9 --spp 64 --time-limit 0.000001 -q --stats-json " + stats.string()),
        0)
        << err;
    {
        std::ifstream in(stats);
        EXPECT_EQ(nlohmann::json::parse(in)["spp"], 1);
    }
    const std::string out = " -o " + (dir / "x.exr").string() + " --res 8x8 ";
    // Single scattering gathers the environment by its sampled directions; a map that cannot
    // be read is named, and nothing is written.
    ASSERT_EQ(run("render " + data("scenes/cloud_grid.json") + out +
                  "--env 1 --env-samples 2 -q --stats-json " + stats.string()),
              0)
        << err;
    {
        std::ifstream in(stats);
        const auto j = nlohmann::json::parse(in);
        EXPECT_EQ(j["environment"], "constant");
        EXPECT_EQ(j["environment_samples"], 2);
    }
    std::filesystem::remove(dir / "x.exr");
    EXPECT_EQ(run("render " + data("scenes/cloud_grid.json") + out + "--env " +
                  (dir / "no-such-sky.exr").string()),
              1);
    EXPECT_NE(err.find("--env: " + (dir / "no-such-sky.exr").string() +
                       ": cannot read the environment map"),
              std::string::npos)
        << err;
    EXPECT_FALSE(std::filesystem::exists(dir / "x.exr"));
    EXPECT_EQ(run("render " + data("scenes/cloud_grid.json") + out + "--bounces 4 --env -1"), 1);
    EXPECT_NE(err.find("--env: radiance must be >= 0"), std::string::npos) << err;
    EXPECT_EQ(run("render " + data("scenes/cloud_grid.json") + out + "--ms-approx octaves=1"), 1);
    EXPECT_NE(err.find("--ms-approx: octaves must be 2 to 64"), std::string::npos) << err;
    EXPECT_EQ(run("render " + data("scenes/cloud_grid.json") + out +
                  "--ms-approx octaves=4 --estimator ratio"),
              1);
    EXPECT_NE(err.find("takes the march or adaptive estimator"), std::string::npos) << err;
    EXPECT_EQ(
        run("render " + data("scenes/cloud_grid.json") + out + "--transport single --bounces 3"),
        1);
    EXPECT_NE(err.find("3 bounces need the path transport"), std::string::npos) << err;
    EXPECT_FALSE(fs::exists(dir / "x.exr"));
}

/// bake and convert write their outputs as render does (cli/outputs.h): a bad output path is
/// refused before any work, a failed run leaves neither the file nor a temporary, and the
/// errors name the file they are about.
TEST_F(Cli, BakeAndConvertWriteCompleteFilesOrNone)
{
    EXPECT_EQ(run("bake " + data("scenes/cloud.json") + " " + (dir / "no/such/x.vdb").string() +
                  " --voxel-size 0.05"),
              1);
    EXPECT_NE(err.find("no/such/x.vdb: folder"), std::string::npos) << err;
    EXPECT_EQ(run("bake " + data("scenes/cloud.json") + " " + (dir / "x.vdb").string() +
                  " --voxel-size 0.00001"),
              1);
    EXPECT_NE(err.find((dir / "x.vdb").string() + ": the field's bounds hold"), std::string::npos)
        << err;
    const fs::path broken = dir / "broken.vdb";
    std::ofstream(broken) << "not a vdb file";
    EXPECT_EQ(run("convert " + broken.string() + " " + (dir / "x.nvdb").string()), 1);
    EXPECT_EQ(err.rfind("vdbmarch: " + broken.string() + ": ", 0), 0u) << err;
    fs::remove(broken);
    EXPECT_EQ(leftovers(), "");
    ASSERT_EQ(run("bake " + data("scenes/cloud.json") + " " + (dir / "x.vdb").string() +
                  " --voxel-size 0.05"),
              0)
        << err;
    ASSERT_EQ(run("convert " + (dir / "x.vdb").string() + " " + (dir / "x.nvdb").string()), 0)
        << err;
    EXPECT_EQ(leftovers(), "x.nvdb x.vdb ");
}

TEST_F(Cli, VersionAndHelp)
{
    EXPECT_EQ(run("--version"), 0);
    EXPECT_EQ(run("render --help"), 0);
}

/// Decodes the 8-bit RGB PNGs writePng makes with libpng (which checks the chunks' CRCs): the
/// file must be 8-bit RGB without alpha; returns its pixels.
std::vector<unsigned char> decodeRgbPng(const fs::path& path, uint32_t& width, uint32_t& height)
{
    png_image png{};
    png.version = PNG_IMAGE_VERSION;
    EXPECT_TRUE(png_image_begin_read_from_file(&png, path.c_str())) << png.message;
    EXPECT_EQ(png.format, png_uint_32(PNG_FORMAT_RGB)) << "8-bit RGB, no alpha";
    width = png.width;
    height = png.height;
    std::vector<unsigned char> rgb(PNG_IMAGE_SIZE(png));
    EXPECT_TRUE(png_image_finish_read(&png, nullptr, rgb.data(), 0, nullptr)) << png.message;
    return rgb;
}

// The PNG is the radiance, sRGB encoded and clamped: 0 -> 0, 1 -> 255, 0.5 -> 188, and
// NaN, negative and over-bright values are clamped.
TEST_F(Cli, PngEncodesSrgb)
{
    Image image;
    image.width = 3;
    image.height = 2;
    image.rgba = {0, 0.5f, 1, 1, 0.25f, 2, -1, 1, NAN,  INFINITY, 0.0031308f, 1,
                  1, 1,    1, 1, 0,     0, 0,  0, 0.5f, 0.5f,     0.5f,       1};
    writePng((dir / "p.png").string(), image, 0.0f);
    uint32_t w = 0, h = 0;
    const std::vector<unsigned char> rgb = decodeRgbPng(dir / "p.png", w, h);
    EXPECT_EQ(w, 3u);
    EXPECT_EQ(h, 2u);
    const std::vector<unsigned char> expected = {0,   188, 255, 137, 255, 0, 0,   0,   10,
                                                 255, 255, 255, 0,   0,   0, 188, 188, 188};
    EXPECT_EQ(rgb, expected);
    writePng((dir / "q.png").string(), image, -1.0f);  // exposure halves: 1 -> 0.5
    EXPECT_EQ(decodeRgbPng(dir / "q.png", w, h)[2], 188);
    EXPECT_THROW(writePng((dir / "no/such/folder/p.png").string(), image, 0.0f), ImageError);
}

// compareImages measures what `vdbmarch compare` prints; the command names the file at fault.
TEST_F(Cli, CompareMeasuresDifferencesAndRefusesMismatchedImages)
{
    Image a, b;
    a.width = b.width = 2;
    a.height = b.height = 1;
    a.rgba = {0, 0, 0, 1, 1, 1, 1, 1};
    b.rgba = {0, 0, 0, 1, 1, 1, 1, 0.5f};
    const ImageDifference d = compareImages(a, b);
    EXPECT_DOUBLE_EQ(d.maxError, 0.5);
    EXPECT_DOUBLE_EQ(d.rmse, std::sqrt(0.25 / 8.0));
    EXPECT_DOUBLE_EQ(d.meanRef[3], 1.0);
    EXPECT_DOUBLE_EQ(d.meanImg[3], 0.75);
    EXPECT_EQ(compareImages(a, a).rmse, 0.0);
    writeExr((dir / "a.exr").string(), a);
    writeExr((dir / "b.exr").string(), b);
    EXPECT_EQ(run("compare " + (dir / "a.exr").string() + " " + (dir / "b.exr").string()), 0)
        << err;
    Image c = a;
    c.width = 1;
    c.height = 2;
    writeExr((dir / "c.exr").string(), c);
    EXPECT_NE(run("compare " + (dir / "a.exr").string() + " " + (dir / "c.exr").string()), 0);
    EXPECT_NE(err.find("c.exr: 1x2, but the reference"), std::string::npos) << err;
    EXPECT_NE(run("compare " + (dir / "a.exr").string() + " " + (dir / "none.exr").string()), 0);
    EXPECT_NE(err.find("none.exr"), std::string::npos) << err;
}

TEST_F(Cli, PreviewPngIsWritten)
{
    const fs::path exr = dir / "c.exr", png = dir / "c.png";
    ASSERT_EQ(run("render " + data("scenes/cutout.json") + " -o " + exr.string() + " --png " +
                  png.string() + " --res 32x18 --steps 32 -q"),
              0)
        << err;
    uint32_t w = 0, h = 0;
    const std::vector<unsigned char> rgb = decodeRgbPng(png, w, h);
    EXPECT_EQ(w, 32u);
    EXPECT_EQ(h, 18u);
    EXPECT_GT(*std::max_element(rgb.begin(), rgb.end()), 0);  // the scene is not black
}

// The sweep renders a reference and every (estimator x steps x attenuation x jitter) run, and
// its error falls as the steps (step depths, samples per pixel) grow; the attenuation
// microbenchmark writes its table; bad lists fail.
TEST_F(Cli, SweepAndAttenuationBench)
{
    const std::string out = (dir / "sweep").string();
    ASSERT_EQ(run("sweep " + data("scenes/cloud.json") +
                  " --res 48x27 --steps 4,16,64 "
                  "--attenuation optical-depth,powf --jitter off --out " +
                  out + " -q"),
              0)
        << err;
    std::ifstream csv(out + "/sweep.csv");
    std::string line;
    std::getline(csv, line);
    EXPECT_EQ(line.rfind("estimator,steps,shadow_steps,step_depth,spp,attenuation,", 0), 0u)
        << line;
    // Per run label (estimator and attenuation), the RMSE in the order the runs were made.
    const auto readRmse = [&]() {
        std::map<std::string, std::vector<double>> rmse;
        while (std::getline(csv, line)) {
            std::stringstream ss(line);
            std::string f[13];
            for (std::string& x : f) std::getline(ss, x, ',');
            rmse[f[0] + " " + f[5]].push_back(std::stod(f[9]));
        }
        return rmse;
    };
    const auto rmse = readRmse();
    ASSERT_EQ(rmse.size(), 2u);
    for (const auto& [variant, e] : rmse) {
        ASSERT_EQ(e.size(), 3u) << variant;
        EXPECT_GT(e[0], e[1]) << variant;
        EXPECT_GT(e[1], e[2]) << variant;
    }
    // Adaptive steps (error falls with the step depth) and ratio tracking (falls with spp).
    ASSERT_EQ(run("sweep " + data("scenes/cloud.json") +
                  " --res 48x27 --steps 64 --estimators "
                  "adaptive,ratio --step-depths 3.2,0.8 --spp 1,16 --attenuation optical-depth "
                  "--jitter off --out " +
                  out + " -q"),
              0)
        << err;
    csv = std::ifstream(out + "/sweep.csv");
    std::getline(csv, line);
    const auto more = readRmse();
    ASSERT_EQ(more.count("adaptive optical-depth"), 1u);
    ASSERT_EQ(more.count("ratio none"), 1u);
    for (const auto& [variant, e] : more) {
        ASSERT_EQ(e.size(), 2u) << variant;
        EXPECT_GT(e[0], 1.5 * e[1]) << variant;
    }
    // Delta tracking needs a grey medium, and the cloud's is not: refused before any render.
    EXPECT_NE(run("sweep " + data("scenes/cloud.json") + " --estimators march,delta --out " + out),
              0);
    EXPECT_NE(err.find("sweep: delta: delta tracking needs a grey medium"), std::string::npos)
        << err;
    EXPECT_NE(run("sweep " + data("scenes/cloud.json") + " --estimators nope --out " + out), 0);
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
