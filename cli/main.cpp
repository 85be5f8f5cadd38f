// vdbmarch: the command line. The only place that knows about files, terminals and exit codes.
#include "cli/charts.h"
#include "cli/distributed.h"
#include "cli/frame.h"
#include "cli/image_io.h"
#include "cli/outputs.h"
#include "cli/progress.h"
#include "cli/run.h"
#include "cli/scene.h"
#include "cli/sweep.h"
#include "core/isolate.h"
#include "march/attenuation_bench.h"
#include "march/passes.h"

#include <CLI/CLI.hpp>

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <future>
#include <iostream>
#include <iterator>
#include <new>
#include <sstream>
#include <stdexcept>

namespace {

using namespace vdbm;

/// `vdbmarch bench attenuation`: the measurement of march/attenuation_bench.h on the CPU and
/// (where a device exists) the GPU, as a table, CSV, Markdown and an SVG chart of error against
/// cost.
int runAttenuationBench(const std::string& outDir, bool quick,
                        const std::vector<std::string>& extra)
{
    const std::vector<int> steps = quick ? std::vector<int>{10, 1000}
                                         : std::vector<int>{10, 100, 1000, 10000, 100000, 1000000};
    const std::vector<double> taus =
        quick ? std::vector<double>{1e-3, 10} : std::vector<double>{1e-6, 1e-3, 1, 10, 80, 1e3};
    std::vector<AttenuationResult> all;
    for (const std::string& f : extra) {
        const auto r = readAttenuationCsv(f);
        all.insert(all.end(), r.begin(), r.end());
    }
    std::fprintf(stderr,
                 "vdbmarch: timing 4 variants x %zu step counts x %zu optical depths on the CPU\n",
                 steps.size(), taus.size());
    const auto cpu = benchAttenuationCpu(steps, taus);
    all.insert(all.end(), cpu.begin(), cpu.end());
    std::string why;
    const auto gpu = benchAttenuationCuda(steps, taus, why);
    if (gpu.empty()) std::fprintf(stderr, "vdbmarch: GPU not measured: %s\n", why.c_str());
    all.insert(all.end(), gpu.begin(), gpu.end());
    std::filesystem::create_directories(outDir);
    OutputFiles outputs;
    const std::string csv = outDir + "/attenuation.csv", md = outDir + "/attenuation.md",
                      svg = outDir + "/attenuation.svg";
    for (const std::string* f : {&csv, &md, &svg}) outputs.add(*f);
    outputs.write(csv, [&](const std::string& file) { writeTextFile(file, attenuationCsv(all)); });
    outputs.write(md,
                  [&](const std::string& file) { writeTextFile(file, attenuationMarkdown(all)); });
    std::printf("%s", attenuationMarkdown(all).c_str());
    {
        const std::string chart = chartSvg(attenuationChart(all));
        outputs.write(svg, [&](const std::string& file) { writeTextFile(file, chart); });
        outputs.publish();
        std::fprintf(stderr, "vdbmarch: %s/attenuation.{csv,md,svg}\n", outDir.c_str());
    }
    return 0;
}

/// Renders the frames of o.frames: every frame pattern in the input, its grid files and the
/// outputs filled with the frame's number. The next frame loads, and uploads to a CUDA device
/// where it renders there, on a thread of its own while the current one renders (unless
/// --no-load-ahead). A frame that fails says why and the rest go on; exits 1 where any failed,
/// naming them.
int runSequence(const RenderOptions& o)
{
    const FrameRange range = sequenceFrames(o);
    std::vector<int> frames;
    int kept = 0;
    for (int i = 0; i < range.count(); ++i) {
        const int frame = range.frame(i);
        if (o.resume && frameComplete(frameOptions(o, frame)))
            ++kept;
        else
            frames.push_back(frame);
    }
    const auto prepare = [&](size_t i) {
        return std::async(o.loadAhead ? std::launch::async : std::launch::deferred,
                          [&o, frame = frames[i]] {
                              PreparedFrame p = prepareFrame(frameOptions(o, frame), frame);
                              if (p.scene && o.loadAhead) uploadAhead(p.options, *p.scene);
                              return p;
                          });
    };
    ProgressBar bar("frames", !o.quiet);
    int rendered = 0;
    std::vector<int> failed;
    std::future<PreparedFrame> next;
    if (!frames.empty()) next = prepare(0);
    for (size_t i = 0; i < frames.size(); ++i) {
        const double done = double(kept + i) / range.count();
        PreparedFrame current = next.get();
        if (i + 1 < frames.size()) next = prepare(i + 1);
        try {
            renderPreparedFrame(current, [&](double x) { bar.update(done + x / range.count()); });
            ++rendered;
        } catch (const std::exception& e) {
            bar.finish();
            std::fprintf(stderr, "vdbmarch: frame %d: %s\n", current.frame, e.what());
            failed.push_back(current.frame);
        }
        bar.update(done + 1.0 / range.count());
    }
    bar.finish();
    std::string list;
    for (size_t i = 0; i < failed.size(); ++i) list += (i ? ", " : "") + std::to_string(failed[i]);
    if (!o.quiet || !failed.empty())
        std::fprintf(stderr, "vdbmarch: %d frames: %d rendered, %d kept (complete), %zu failed%s\n",
                     range.count(), rendered, kept, failed.size(),
                     failed.empty() ? "" : (" (" + list + ")").c_str());
    return failed.empty() ? 0 : 1;
}

int runRender(const RenderOptions& o)
{
    if (!o.frames.empty()) return runSequence(o);
    renderFrame(o);
    return 0;
}

std::string formatBytes(uint64_t b)
{
    char buf[64];
    if (b >= (1u << 20))
        std::snprintf(buf, sizeof buf, "%.1f MiB", double(b) / (1 << 20));
    else
        std::snprintf(buf, sizeof buf, "%.1f KiB", double(b) / 1024);
    return buf;
}

void printInfo(const GridInfo& g)
{
    std::printf("grid '%s': %s, class %s%s\n", g.name.c_str(), g.type.c_str(), g.gridClass.c_str(),
                g.isFloat ? "" : " (not renderable: not a float grid)");
    std::printf("  voxel size   %g %g %g\n", g.voxelSize[0], g.voxelSize[1], g.voxelSize[2]);
    if (!g.transform.empty()) std::printf("  transform    %s\n", g.transform.c_str());
    std::printf("  active       %llu voxels\n", (unsigned long long)g.activeVoxels);
    std::printf("  index bbox   [%lld %lld %lld] .. [%lld %lld %lld]\n", (long long)g.indexMin[0],
                (long long)g.indexMin[1], (long long)g.indexMin[2], (long long)g.indexMax[0],
                (long long)g.indexMax[1], (long long)g.indexMax[2]);
    std::printf("  world bbox   [%g %g %g] .. [%g %g %g]\n", g.worldMin[0], g.worldMin[1],
                g.worldMin[2], g.worldMax[0], g.worldMax[1], g.worldMax[2]);
    if (g.isFloat) std::printf("  values       %g .. %g\n", g.minValue, g.maxValue);
    std::printf("  memory       %s\n", formatBytes(g.memoryBytes).c_str());
}

}  // namespace

/// Floating-point options refuse NaN and infinities: CLI11's ranges let NaN through.
const CLI::Validator kFinite(
    [](std::string& text) -> std::string {
        char* end = nullptr;
        const double v = std::strtod(text.c_str(), &end);
        if (end != text.c_str() && !std::isfinite(v))
            return "'" + text + "' is not a finite number";
        return {};
    },
    "FINITE");

/// Floating-point options within [lo, hi]: CLI11's Range lets NaN through and prints its
/// bounds with every digit of a double (1e30 as 31 of them).
CLI::Validator finiteIn(double lo, double hi)
{
    char bounds[64];
    std::snprintf(bounds, sizeof bounds, "[%g, %g]", lo, hi);
    return CLI::Validator(
        [lo, hi, range = std::string(bounds)](std::string& text) -> std::string {
            char* end = nullptr;
            const double v = std::strtod(text.c_str(), &end);
            if (end == text.c_str() || *end) return "'" + text + "' is not a number";
            if (!std::isfinite(v)) return "'" + text + "' is not a finite number";
            if (!(v >= lo && v <= hi)) return "'" + text + "' is not in " + range;
            return {};
        },
        bounds);
}

/// Whether a run may malloc tens of MB or more: a bake, or a .vdb file of 16 MiB or more (or a
/// frame pattern of them) named on the command line or in a scene file named there. OpenVDB
/// builds its trees from malloc's memory; an .nvdb grid and the grids' tables are read into
/// memory on huge pages of their own (core/huge_pages.h).
bool parsesLargeGrids(int argc, char** argv)
{
    namespace fs = std::filesystem;
    constexpr uintmax_t kLarge = uintmax_t(16) << 20, kLargestScene = uintmax_t(1) << 20;
    const auto large = [&](const fs::path& p) {
        const std::string s = p.string();
        if (!isGridFile(s) || p.extension() != ".vdb") return false;
        std::error_code ec;
        const uintmax_t size = fs::file_size(p, ec);
        return hasFramePattern(s) || (!ec && size >= kLarge);
    };
    if (argc > 1 && std::string(argv[1]) == "bake") return true;
    for (int i = 1; i < argc; ++i) {
        const fs::path arg = argv[i];
        if (large(arg)) return true;
        std::error_code ec;
        if (arg.extension() != ".json" || fs::file_size(arg, ec) > kLargestScene || ec) continue;
        // The scene's quoted strings that name grid files, relative to its folder.
        std::ifstream in(arg);
        const std::string text((std::istreambuf_iterator<char>(in)),
                               std::istreambuf_iterator<char>());
        for (size_t open = text.find('"'); open != std::string::npos;) {
            const size_t close = text.find('"', open + 1);
            if (close == std::string::npos) break;
            if (large(arg.parent_path() / text.substr(open + 1, close - open - 1))) return true;
            open = text.find('"', close + 1);
        }
    }
    return false;
}

/// Starts this process again, once, with glibc's malloc on transparent huge pages where the
/// kernel offers them, the run parses large grids (parsesLargeGrids) and the user set no malloc
/// tunables (glibc reads them only at start). Such a parse mallocs hundreds of MB: on 4 KiB
/// pages its page faults took most of it (docs/results/load.md); the start again costs about
/// 60 ms (libopenvdb's relocations), which other runs keep. VDBMARCH_SMALL_PAGES=1 keeps the
/// process as it is.
void restartOnHugePages(int argc, char** argv)
{
    if (std::getenv("GLIBC_TUNABLES") || std::getenv("VDBMARCH_SMALL_PAGES")) return;
    if (!parsesLargeGrids(argc, argv)) return;
    std::ifstream thp("/sys/kernel/mm/transparent_hugepage/enabled");
    std::string modes;
    std::getline(thp, modes);
    if (modes.find("[never]") != std::string::npos || modes.empty()) return;
    setenv("GLIBC_TUNABLES", "glibc.malloc.hugetlb=1", 1);
    execv("/proc/self/exe", argv);
    unsetenv("GLIBC_TUNABLES");  // the exec failed: carry on as we are
}

int main(int argc, char** argv)
{
    restartOnHugePages(argc, argv);
    startIsolatedReaders();  // before TBB or CUDA start threads
    const MpiSession mpi(argc, argv);
    const MpiRanks& ranks = mpi.ranks();
    CLI::App app{"vdbmarch: volumetric ray marching of VDB grids and procedural media"};
    app.require_subcommand(0, 1);
    // Bad flags get one line, as every other error does.
    app.failure_message([&](const CLI::App*, const CLI::Error& e) {
        return ranks.rank == 0 ? "vdbmarch: " + std::string(e.what()) + " (see --help)\n"
                               : std::string();
    });
    bool version = false;
    app.add_flag("--version", version, "print the version and exit");

    RenderOptions ro;
    CLI::App* render = app.add_subcommand("render", "render a scene to EXR");
    render->add_option("scene", ro.input, "scene file (.json) or grid file (.vdb, .nvdb)")
        ->required();
    render
        ->add_option("-o,--output", ro.output, "output EXR (RGBA float, alpha = 1 - transmittance)")
        ->required();
    render->add_option("--png", ro.png, "also write an sRGB PNG preview");
    render->add_option("--res", ro.resolution, "resolution WxH");
    render
        ->add_option("--steps", ro.steps, "primary steps per ray segment")

        ->check(CLI::Range(1, 100000000));
    render
        ->add_option("--shadow-steps", ro.shadowSteps, "steps per shadow ray (0: no shadows)")

        ->check(CLI::Range(0, 100000000));
    render->add_option("--attenuation", ro.attenuation, "incremental | powf | pow | optical-depth")
        ->check(CLI::IsMember(namesIn(kAttenuationNames)));
    render
        ->add_option("--estimator", ro.estimator,
                     "march (fixed steps) | adaptive (steps sized by the majorants) | ratio | "
                     "delta (unbiased tracking)")
        ->check(CLI::IsMember(namesIn(kEstimatorNames)));
    render
        ->add_option("--transport", ro.transport,
                     "single (single scattering, by --estimator) | octaves (an approximation "
                     "of multiple scattering) | path (volumetric path tracing: multiple "
                     "scattering, unbiased) | auto (picked from the medium's optical depth and "
                     "albedo)")
        ->check(CLI::IsMember([] {
            std::vector<std::string> names = namesIn(kTransportNames);
            names.push_back("auto");
            return names;
        }()));
    render
        ->add_option("--bounces", ro.bounces,
                     "path: the most scattering events a path takes (above 1: the path "
                     "transport; default 1)")
        ->check(CLI::Range(1, 1000000));
    render->add_option("--ms-approx", ro.msApprox,
                       "the multiple-scattering approximation: octaves=K[,a=A][,b=B][,c=C] "
                       "(Wrenninge et al.; march and adaptive; sets --transport octaves)");
    render->add_option("--aov", ro.aov,
                       "EXR layers beside RGBA, comma separated: T (transmittance per channel), "
                       "depth (depth.Z, depth.mean), lights (light.<name>, environment, "
                       "emission), direct and indirect (paths of 2+ bounces), albedo, or all");
    render->add_flag("--progress", ro.passes,
                     "render the samples in passes of one per pixel, showing samples done and "
                     "the running estimate's noise (relative RMS standard error)");
    render
        ->add_option("--time-limit", ro.timeLimit,
                     "render passes (as --progress) until this many seconds are spent, at most "
                     "--spp; the stats say how many were taken")
        ->check(finiteIn(0.0, 1e7));
    render->add_option("--env", ro.environment,
                       "environment light: a lat-long EXR map (FILE.exr), or a constant radiance "
                       "R,G,B or one number (default: the scene's, else none)");
    render
        ->add_option("--env-samples", ro.envSamples,
                     "directions toward the environment per lit sample, each with a shadow ray "
                     "(single scattering and octaves; default 1)")
        ->check(CLI::Range(1, 1024));
    render
        ->add_option("--step-depth", ro.stepDepth,
                     "adaptive: the most optical depth one step may hold (default 0.1)")
        ->check(finiteIn(1e-6, 100.0));
    render
        ->add_option("--spp", ro.spp, "samples per pixel")

        ->check(CLI::Range(1, 65536));
    render
        ->add_option("--seed", ro.seed, "seed of the jitter hash")

        ->check(CLI::Range(0, 1 << 30));
    render->add_flag("--jitter", ro.jitter, "jittered sample positions instead of midpoints");
    render
        ->add_option("--cutoff", ro.cutoff,
                     "stop rays whose transmittance falls below this (biased; 0: off)")
        ->check(finiteIn(0.0, 0.999));
    render
        ->add_option("--roulette", ro.roulette,
                     "Russian roulette once T falls below this (unbiased: rays end early at "
                     "random, the survivors reweighted; march and adaptive; default 0.1, 0: off)")
        ->check(finiteIn(0.0, 0.999));
    render
        ->add_option("--shadow-roulette", ro.shadowRoulette,
                     "Russian roulette on shadow rays: a lit step lighting less than this share "
                     "of its pixel casts them at random, reweighted (unbiased; march and "
                     "adaptive; default 0.1, 0: every lit step)")
        ->check(finiteIn(0.0, 0.999));
    render
        ->add_option("--min-density", ro.minDensity,
                     "treat samples at or below this density as empty (biased, as vdb_render's "
                     "-cutoff; 0: off)")
        ->check(finiteIn(0.0, 1e30));
    render
        ->add_option("--threads", ro.threads, "CPU threads (0: all cores)")

        ->check(CLI::Range(0, 4096));
    render->add_option("--camera", ro.camera, "persp | ortho")
        ->check(CLI::IsMember({"persp", "ortho"}));
    render->add_option("--translate", ro.translate, "camera position X,Y,Z");
    render->add_option("--lookat", ro.lookat, "camera target X,Y,Z");
    render->add_option("--up", ro.up, "camera up vector X,Y,Z");
    render->add_option("--fov", ro.fov, "horizontal field of view in degrees")
        ->check(finiteIn(0.01, 179.0));
    render->add_option("--frame", ro.frame, "orthographic frame width")
        ->check(kFinite)
        ->check(CLI::PositiveNumber);
    render->add_option("--exposure", ro.exposure, "PNG preview exposure in stops")
        ->check(finiteIn(-50.0, 50.0));
    render->add_option("--stats-json", ro.statsJson, "write run statistics as JSON");
    render->add_option("--step-voxels", ro.stepVoxels, "primary step length in voxels (grids)")
        ->check(finiteIn(1e-6, 1e9));
    render
        ->add_option("--shadow-step-voxels", ro.shadowStepVoxels,
                     "shadow step length in voxels (grids)")
        ->check(finiteIn(1e-6, 1e9));
    render->add_option("--grid", ro.gridName,
                       "grid to render from a .vdb/.nvdb file (default: first float grid)");
    render->add_flag("--nan-to-zero", ro.nanToZero,
                     "replace NaN/Inf voxels with 0 (with a warning) instead of refusing");
    render->add_flag("--no-skip", ro.noSkip, "march empty space too (no empty-space skipping)");
    render
        ->add_option("--backend", ro.backend, "auto | cpu | cuda (auto: cuda when a device exists)")
        ->check(CLI::IsMember({"auto", "cpu", "cuda"}));
    render
        ->add_option(
            "--shadow-strategy", ro.shadowStrategy,
            "CUDA shadow rays: auto (small images: per-step for a grid with 1000+ steps and "
            "100+ shadow steps, per-light with 4+ lights; else inline) | inline (one thread per "
            "pixel) | per-light (a lane per light) | per-step (lanes share a pixel's lit steps)")
        ->check(CLI::IsMember(namesIn(kShadowStrategyNames)));
    render
        ->add_option("--step-lanes", ro.stepLanes,
                     "lanes per pixel of the per-step shadow strategy: 4 or 8 (default 8)")
        ->check(CLI::IsMember({4, 8}));
    render->add_flag("--force", ro.force,
                     "render even what the work estimate refuses (frames over 8 GiB, over 1e13 "
                     "density samples)");
    render->add_flag("-q,--quiet", ro.quiet, "print nothing but errors");
    render->add_option("--frames", ro.frames,
                       "render a sequence, frames A-B[:STEP]: the frame number fills the "
                       "%04d-style pattern of the input (or its grid files) and of every output");
    render->add_flag("--resume", ro.resume,
                     "with --frames: keep frames whose outputs are already complete");
    render->add_flag("!--no-load-ahead", ro.loadAhead,
                     "with --frames: load each frame only once the one before is written, "
                     "instead of while it renders (one frame's grids in memory, and on the device, "
                     "at a time)");

    std::string infoFile;
    CLI::App* info = app.add_subcommand(
        "info", "describe the grids of a .vdb or .nvdb file, or a mesh (.obj, .ply, .stl, ...)");
    info->add_option("file", infoFile, "grid or mesh file")->required();

    std::string convIn, convOut, convGrid;
    bool convNan = false;
    CLI::App* convert =
        app.add_subcommand("convert", "convert a float grid of a .vdb file to .nvdb");
    convert->add_option("input", convIn, ".vdb file")->required();
    convert->add_option("output", convOut, ".nvdb file")->required();
    convert->add_option("--grid", convGrid, "grid name (default: first float grid)");
    convert->add_flag("--nan-to-zero", convNan,
                      "replace NaN/Inf voxels with 0 instead of refusing");

    std::string benchOut = "out/bench";
    bool benchQuick = false;
    std::vector<std::string> benchCsv;
    CLI::App* bench = app.add_subcommand("bench", "microbenchmarks");
    CLI::App* benchAtt = bench->add_subcommand(
        "attenuation",
        "cost per step and error against the closed form of every attenuation variant");
    benchAtt->add_option("--out", benchOut,
                         "folder for attenuation.csv/.md/.svg (default out/bench)");
    benchAtt->add_flag("--quick", benchQuick, "two step counts and two optical depths");
    benchAtt
        ->add_option("--csv", benchCsv,
                     "attenuation.csv of another run (e.g. the GPU machine) to include")
        ->check(CLI::ExistingFile);
    bench->require_subcommand(1);

    std::string sweepScene, sweepSteps = "8,16,32,64,128", sweepAtt = "all", sweepRes;
    std::string sweepJitter = "both", sweepEstimators = "march", sweepDepths, sweepSpp;
    SweepOptions so;
    CLI::App* sweep = app.add_subcommand(
        "sweep",
        "error against a reference vs time over estimators, steps, attenuation, jitter (CPU)");
    sweep->add_option("scene", sweepScene, "scene file (.json)")->required();
    sweep->add_option("--steps", sweepSteps,
                      "primary step counts, comma-separated (shadow steps scale alike)");
    sweep->add_option("--attenuation", sweepAtt, "all, or a comma-separated list of variants");
    sweep->add_option("--estimators", sweepEstimators,
                      "comma-separated: march, adaptive, ratio, delta (default march)");
    sweep->add_option("--step-depths", sweepDepths,
                      "adaptive step depths, comma-separated (default 0.8,0.4,0.2,0.1,0.05)");
    sweep->add_option(
        "--spp", sweepSpp,
        "samples per pixel of the tracking runs, comma-separated (default 1,4,16,64)");
    sweep->add_option("--jitter", sweepJitter, "off | on | both")
        ->check(CLI::IsMember({"off", "on", "both"}));
    sweep
        ->add_option("--reference-steps", so.referenceSteps,
                     "reference steps (default 8 x the most)")

        ->check(CLI::Range(1, 100000000));
    sweep->add_option("--res", sweepRes, "resolution WxH (default: the scene's)");
    sweep
        ->add_option("--threads", so.threads, "CPU threads (0: all cores)")

        ->check(CLI::Range(0, 4096));
    sweep->add_option("--out", so.outDir, "folder for sweep.csv/.md/.svg (default out/sweep)");
    sweep->add_flag("-q,--quiet", so.quiet, "print nothing but errors");

    std::string compareRef, compareImg;
    CLI::App* compare = app.add_subcommand(
        "compare", "how an EXR differs from a reference EXR: RMSE, largest difference, means");
    compare->add_option("reference", compareRef, "reference .exr")->required();
    compare->add_option("image", compareImg, ".exr to compare")->required();

    std::string chartCsv, chartOut, chartTitle;
    CLI::App* chart = app.add_subcommand(
        "chart",
        "chart a results CSV (a sweep's, attenuation.csv, transport.csv, load.csv) as SVG");
    chart
        ->add_option("csv", chartCsv,
                     "the CSV a sweep, bench attenuation, vdbmarch_bench --transport or "
                     "bench/load_sweep.sh wrote")
        ->required();
    chart->add_option("-o,--output", chartOut, "the .svg (default: the CSV's name, .svg)");
    chart->add_option("--title", chartTitle, "the chart's title (default: the table's)");

    std::string bakeScene, bakeOut;
    double voxelSize = 0.0;
    bool bakeQuiet = false;
    CLI::App* bake =
        app.add_subcommand("bake", "voxelize a scene's procedural density into a VDB fog grid");
    bake->add_option("scene", bakeScene, "scene file (.json)")->required();
    bake->add_option("output", bakeOut, ".vdb file")->required();
    bake->add_option("--voxel-size", voxelSize, "voxel size in world units")
        ->required()
        ->check(kFinite)
        ->check(CLI::PositiveNumber);
    bake->add_flag("-q,--quiet", bakeQuiet, "print nothing but errors");

    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return app.exit(e);
    }
    if (version) {
        std::printf("vdbmarch %s\n", VDBMARCH_VERSION);
        return 0;
    }
    try {
        if (ranks.size > 1 && !*render) {
            if (ranks.rank == 0)
                std::fprintf(stderr, "vdbmarch: only render runs over MPI ranks\n");
            return 2;
        }
        if (ranks.size > 1) return renderOverRanks(ranks, ro);
        if (*render) return runRender(ro);
        if (*benchAtt) return runAttenuationBench(benchOut, benchQuick, benchCsv);
        if (*compare) {
            const Image ref = readExr(compareRef), img = readExr(compareImg);
            if (ref.width != img.width || ref.height != img.height)
                throw ImageError(compareImg + ": " + std::to_string(img.width) + "x" +
                                 std::to_string(img.height) + ", but the reference " + compareRef +
                                 " is " + std::to_string(ref.width) + "x" +
                                 std::to_string(ref.height));
            const ImageDifference d = compareImages(ref, img);
            std::printf("rmse %.6g max %.6g psnr %.4g\n", d.rmse, d.maxError, d.psnr);
            std::printf("mean reference %.6g %.6g %.6g %.6g\nmean image     %.6g %.6g %.6g %.6g\n",
                        d.meanRef[0], d.meanRef[1], d.meanRef[2], d.meanRef[3], d.meanImg[0],
                        d.meanImg[1], d.meanImg[2], d.meanImg[3]);
            return 0;
        }
        if (*chart) {
            if (chartOut.empty())
                chartOut = std::filesystem::path(chartCsv).replace_extension(".svg").string();
            OutputFiles outputs;
            outputs.add(chartOut, "--output");
            const std::string svg = chartOfCsv(chartCsv, chartTitle);
            outputs.write(chartOut, [&](const std::string& file) { writeTextFile(file, svg); });
            outputs.publish();
            return 0;
        }
        if (*sweep) {
            const auto list = [&](const std::string& text, const char* what) {
                std::vector<std::string> items;
                std::stringstream ss(text);
                for (std::string item; std::getline(ss, item, ',');)
                    if (!item.empty()) items.push_back(item);
                if (items.empty()) throw std::invalid_argument(std::string(what) + ": empty list");
                return items;
            };
            so.steps.clear();
            for (const std::string& s : list(sweepSteps, "--steps")) {
                char* end = nullptr;
                const long v = std::strtol(s.c_str(), &end, 10);
                if (*end || v < 1 || v > 10000000)
                    throw std::invalid_argument("--steps: '" + s +
                                                "' is not a step count (1..1e7)");
                so.steps.push_back(int(v));
            }
            if (sweepAtt != "all") {
                so.attenuations.clear();
                for (const std::string& a : list(sweepAtt, "--attenuation"))
                    so.attenuations.push_back(attenuationFromName(a));
            }
            so.estimators.clear();
            for (const std::string& e : list(sweepEstimators, "--estimators"))
                so.estimators.push_back(estimatorFromName(e));
            if (!sweepDepths.empty()) {
                so.stepDepths.clear();
                for (const std::string& s : list(sweepDepths, "--step-depths")) {
                    char* end = nullptr;
                    const float v = std::strtof(s.c_str(), &end);
                    if (*end || !(v >= 1e-6f && v <= 100.0f))
                        throw std::invalid_argument("--step-depths: '" + s +
                                                    "' is not a step depth (1e-6..100)");
                    so.stepDepths.push_back(v);
                }
            }
            if (!sweepSpp.empty()) {
                so.spp.clear();
                for (const std::string& s : list(sweepSpp, "--spp")) {
                    char* end = nullptr;
                    const long v = std::strtol(s.c_str(), &end, 10);
                    if (*end || v < 1 || v > 65536)
                        throw std::invalid_argument("--spp: '" + s +
                                                    "' is not a sample count (1..65536)");
                    so.spp.push_back(int(v));
                }
            }
            so.jitter = sweepJitter == "both" ? std::vector<bool>{false, true}
                                              : std::vector<bool>{sweepJitter == "on"};
            if (!sweepRes.empty()) {
                int w = 0, h = 0;
                char x = 0;
                std::stringstream ss(sweepRes);
                if (!(ss >> w >> x >> h) || x != 'x' || w < 1 || h < 1 || w > 16384 || h > 16384)
                    throw std::invalid_argument("--res: expected WxH, e.g. 320x180");
                so.width = w, so.height = h;
            }
            const Scene scene = loadScene(sweepScene);
            runSweep(scene, so);
            if (!so.quiet)
                std::fprintf(stderr, "vdbmarch: %s/sweep.{csv,md,svg}\n", so.outDir.c_str());
            return 0;
        }
        if (*info) {
            if (isGridFile(infoFile)) {
                for (const GridInfo& g : describeFile(infoFile)) printInfo(g);
            } else {
                size_t dropped = 0;
                const TriangleMesh mesh = loadMesh(infoFile, Affine{}, &dropped);
                const MeshReport r = analyzeMesh(mesh);
                std::printf(
                    "mesh %s\n  triangles: %zu (%zu degenerate dropped), vertices: %zu "
                    "(welded)\n  bbox: [%g, %g, %g] .. [%g, %g, %g]\n  closed: %s, "
                    "manifold: %s (%zu boundary edges, %zu non-manifold edges)\n",
                    infoFile.c_str(), r.triangles, dropped, r.vertices, r.bounds.lo.x,
                    r.bounds.lo.y, r.bounds.lo.z, r.bounds.hi.x, r.bounds.hi.y, r.bounds.hi.z,
                    r.closed() ? "yes" : "no", r.manifold() ? "yes" : "no", r.boundaryEdges,
                    r.nonManifoldEdges);
                if (!r.closed())
                    std::printf("  as bounds: refused unless the scene sets \"parity\": true\n");
            }
            return 0;
        }
        if (*convert) {
            LoadOptions lo;
            lo.gridName = convGrid;
            lo.nan = convNan ? NanPolicy::ReplaceWithZero : NanPolicy::Refuse;
            // The input is read before the output is written, so that its errors name it.
            OutputFiles outputs;
            outputs.add(convOut, "output");
            const auto grid = loadGrid(convIn, lo);
            outputs.write(convOut, [&](const std::string& file) { writeNanoVdb(*grid, file); });
            outputs.publish();
            const GridInfo& g = grid->info;
            std::fprintf(stderr, "vdbmarch: %s: grid '%s' (%llu voxels) written to %s\n",
                         convIn.c_str(), g.name.c_str(), (unsigned long long)g.activeVoxels,
                         convOut.c_str());
            return 0;
        }
        if (*bake) {
            OutputFiles outputs;
            outputs.add(bakeOut, "output");
            const Scene scene = loadScene(bakeScene);
            // An emitter's procedural field is baked beside the density: a temperature in
            // kelvin, or the emission field's value.
            std::vector<BakedChannel> channels;
            const EmitterSpec& e = scene.job.emitter;
            if (e.map == EmissionMap::Temperature && !e.source.hasGrid)
                channels.push_back({"temperature", e.source.field, e.scale, e.offset});
            if (e.map == EmissionMap::Field && !e.source.hasGrid)
                channels.push_back({"emission", e.source.field, 1.0f, 0.0f});
            GridInfo g;
            outputs.write(bakeOut, [&](const std::string& file) {
                ProgressBar bar("bake", !bakeQuiet);
                g = bakeToVdb(scene.density, voxelSize, file, channels,
                              [&](double fraction) { bar.update(fraction); });
                bar.finish();
            });
            outputs.publish();
            if (!bakeQuiet)
                std::fprintf(stderr,
                             "vdbmarch: %s: %llu active voxels, values %g..%g%s%s%s, written "
                             "to %s\n",
                             bakeScene.c_str(), (unsigned long long)g.activeVoxels, g.minValue,
                             g.maxValue, channels.empty() ? "" : ", with the grid '",
                             channels.empty() ? "" : channels[0].name.c_str(),
                             channels.empty() ? "" : "'", bakeOut.c_str());
            return 0;
        }
        std::cout << app.help();
        return 2;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "vdbmarch: %s\n", e.what());
        return 1;
    }
}
