// Render benchmark: CPU (all cores) vs GPU over resolution, primary steps, shadow steps and
// lights, on the data/ cloud grid and the procedural cloud. Prints a table and writes
// render-bench.md and render-bench.csv into the folder given as the first argument.
//
//   vdbmarch_bench OUTDIR [--quick] [--no-cpu] [--grid FILE] [--max-seconds S]
//                         [--gpu-row-seconds S] [--cpu-row-seconds S] [--estimators]
//                         [--skip-table] [--transport]
//
// --estimators runs the estimator table instead (estimators.md/.csv): every estimator at
// several costs on the grid and the procedural cloud (grey medium, one light), with its time
// and its RMSE against a converged march on the same backend (GPU when there is one): the
// speed-vs-accuracy sweep's device column.
//
// --skip-table runs the skipping table instead (skipping.md/.csv): grid frames with and
// without empty-space skipping (same images), on the GPU when there is one.
//
// --transport runs the transport table instead (transport.md/.csv): single scattering, the
// octaves' approximation and the path tracer at 1 to 256 spp on the grid and the procedural
// cloud, with time and RMSE against a converged path-traced reference (GPU when there is one),
// and the path tracer's paths per second at 1920x1080, 16 bounces, on both backends.

#include "bench/bench_scene.h"
#include "cli/charts.h"
#include "cli/image_io.h"
#include "core/isolate.h"
#include "march/render.h"
#include "volume/volume.h"

#include <tbb/global_control.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

using namespace vdbm;
using namespace vdbm::bench;

namespace {

struct Row {
    std::string field, res, strategy, note;
    int steps, shadow, lights;
    double gpuMs = -1, kernelMs = -1, launchMs = -1, copyMs = -1, cpuMs = -1;
    uint64_t samples = 0, shadowSamples = 0;
    int registers = 0, localBytes = 0;
    double occupancy = 0;
};

std::string fmt(const char* f, double v)
{
    char b[64];
    std::snprintf(b, sizeof b, f, v);
    return b;
}

/// A CSV field: quoted (RFC 4180) where it holds a comma, a quote or a line break.
std::string csvField(const std::string& v)
{
    if (v.find_first_of(",\"\n") == std::string::npos) return v;
    std::string q = "\"";
    for (char c : v) q += c == '"' ? std::string("\"\"") : std::string(1, c);
    return q + '"';
}

double since(std::chrono::steady_clock::time_point t)
{
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

/// RMSE over every RGBA value of two images of the same size.
double rmse(const Image& a, const Image& b)
{
    double sum = 0.0;
    for (size_t i = 0; i < a.rgba.size(); ++i) {
        const double d = double(a.rgba[i]) - double(b.rgba[i]);
        sum += d * d;
    }
    return a.rgba.empty() ? 0.0 : std::sqrt(sum / double(a.rgba.size()));
}

/// The date and time now, as results record it.
std::string utcNow()
{
    char b[32];
    const std::time_t now = std::time(nullptr);
    std::strftime(b, sizeof b, "%Y-%m-%d %H:%M UTC", std::gmtime(&now));
    return b;
}

/// Where a table's renders run: the GPU when there is one, else the CPU.
std::string backendName(const CudaDevice& dev)
{
    return dev.available ? "GPU: " + dev.name : "CPU (" + dev.reason + ")";
}

RenderStats renderOn(const CudaDevice& dev, const DensitySpec& spec, const RenderJob& job,
                     Image& image)
{
    return dev.available ? renderCuda(spec, job, image) : renderCpu(spec, job, image);
}

/// Writes OUTDIR/NAME.md and NAME.csv and prints the table; 0, or 1 when a file cannot be written.
int writeTable(const std::string& outDir, const std::string& name, const std::string& md,
               const std::string& csv)
{
    std::ofstream mdFile(outDir + "/" + name + ".md"), csvFile(outDir + "/" + name + ".csv");
    mdFile << md;
    csvFile << csv;
    if (!mdFile || !csvFile) {
        std::fprintf(stderr, "vdbmarch_bench: cannot write %s/%s.{md,csv}\n", outDir.c_str(),
                     name.c_str());
        return 1;
    }
    std::printf("%s", md.c_str());
    return 0;
}

/// Largest difference between two images' values (sizes equal).
double maxDifference(const Image& a, const Image& b)
{
    double m = 0.0;
    for (size_t i = 0; i < a.rgba.size(); ++i)
        m = std::max(m, std::fabs(double(a.rgba[i]) - double(b.rgba[i])));
    return m;
}

/// The skipping table (see the top of the file): frame time with and without empty-space
/// skipping on the grid, on the GPU (the CPU without one). Each time is the best of three
/// renders taken in turns with the other setting's.
int skipTable(const std::string& outDir, const LoadedGrid& grid, bool quick)
{
    const CudaDevice dev = probeCuda();
    const auto render = [&](const DensitySpec& spec, const RenderJob& job, Image& image) {
        return renderOn(dev, spec, job, image);
    };
    DensitySpec spec[2];  // [0] skipping, [1] every sample taken
    for (int k = 0; k < 2; ++k) {
        spec[k].hasGrid = true;
        spec[k].grid = makeGridField(grid, 1.0f, k == 0);
    }
    std::ostringstream md, csv;
    const std::string date = utcNow();
    md << "# Empty-space skipping: time with and without\n\n"
       << date << ", " << backendName(dev) << ", the data/ cloud grid ("
       << grid.grid()->tree().nodeCount(0) << " leaves, " << grid.tables.bricks.brickCount
       << " bricks, "
       << fmt("%.1f", double(grid.tables.brickValues.size()) * sizeof(float) / (1 << 20))
       << " MiB). Written by `vdbmarch_bench OUTDIR --skip-table` "
          "(bench/render_bench.cpp). ms: best of 3 (kernels and the copy back), the settings "
          "taken in turns after a warm-up; samples: density look-ups, primary + shadow; max "
          "diff: largest difference of any RGBA value between the two images.\n\n"
       << "| res | steps | shadow | lights | ms skipping | ms every sample | speed-up | samples "
          "skipping | samples every | G samples/s skipping | G samples/s every | max diff |\n"
       << "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
    csv << "resolution,steps,shadow_steps,lights,ms_skip,ms_noskip,samples_skip,samples_noskip,"
           "max_diff\n";
    struct Config {
        int w, h, steps, shadow, lights;
    };
    std::vector<Config> configs;
    // --quick (for a CPU): 120x68 only.
    const std::vector<Config> sizes =
        quick ? std::vector<Config>{{120, 68, 0, 0, 0}}
              : std::vector<Config>{{480, 270, 0, 0, 0}, {1920, 1080, 0, 0, 0}};
    for (Config r : sizes)
        for (int steps : {100, 1000})
            for (int shadow : {0, 10, 100}) {
                if (r.w > 480 && steps * shadow > 1000 * 10) continue;  // seconds a frame
                configs.push_back({r.w, r.h, steps, shadow, shadow > 0 ? 1 : 0});
            }
    if (!quick) configs.push_back({480, 360, 10000, 10, 1});  // the seed paper's worst case
    for (const Config& c : configs) {
        RenderJob job = benchJob(c.w, c.h, c.lights);
        job.march.steps = c.steps;
        job.march.shadowSteps = c.shadow;
        Image image[2];
        RenderStats best[2];
        for (int k = 0; k < 2; ++k) render(spec[k], job, image[k]);  // warm-up
        for (int rep = 0; rep < 3; ++rep)
            for (int k = 0; k < 2; ++k) {
                const RenderStats st = render(spec[k], job, image[k]);
                if (rep == 0 || st.seconds < best[k].seconds) best[k] = st;
            }
        const double diff = maxDifference(image[0], image[1]);
        const auto rate = [](const RenderStats& st) {
            return double(st.densitySamples) / st.seconds / 1e9;
        };
        const std::string res = std::to_string(c.w) + "x" + std::to_string(c.h);
        md << "| " << res << " | " << c.steps << " | " << c.shadow << " | " << c.lights << " | "
           << fmt("%.2f", best[0].seconds * 1e3) << " | " << fmt("%.2f", best[1].seconds * 1e3)
           << " | " << fmt("%.2fx", best[1].seconds / best[0].seconds) << " | "
           << fmt("%.3g", double(best[0].densitySamples)) << " | "
           << fmt("%.3g", double(best[1].densitySamples)) << " | " << fmt("%.1f", rate(best[0]))
           << " | " << fmt("%.1f", rate(best[1])) << " | " << fmt("%.2g", diff) << " |\n";
        csv << res << ',' << c.steps << ',' << c.shadow << ',' << c.lights << ','
            << best[0].seconds * 1e3 << ',' << best[1].seconds * 1e3 << ','
            << best[0].densitySamples << ',' << best[1].densitySamples << ',' << diff << '\n';
        std::fprintf(stderr,
                     "%-9s steps %5d shadow %3d: skipping %9.2f ms, every sample %9.2f ms\n",
                     res.c_str(), c.steps, c.shadow, best[0].seconds * 1e3, best[1].seconds * 1e3);
    }
    return writeTable(outDir, "skipping", md.str(), csv.str());
}

/// A row's strategy as the tables print it: `inline`, `per-light`, `per-step 8`.
std::string strategyLabel(ShadowStrategy strategy, int stepLanes)
{
    std::string label = strategyName(strategy);
    if (strategy == ShadowStrategy::PerStep) label += " " + std::to_string(stepLanes);
    return label;
}

/// The estimator table (see the top of the file).
int estimatorTable(const std::string& outDir, const DensitySpec& grid, const DensitySpec& proc,
                   bool quick)
{
    const CudaDevice dev = probeCuda();
    const auto render = [&](const DensitySpec& spec, const RenderJob& job, Image& image) {
        return renderOn(dev, spec, job, image);
    };
    const RenderJob base = benchJob(quick ? 120 : 480, quick ? 68 : 270, 1);
    std::ostringstream md, csv;
    const std::string date = utcNow();
    md << "# Estimators: time and error\n\n"
       << date << ", " << backendName(dev) << ", " << base.width << "x" << base.height
       << ", one light. Written by `vdbmarch_bench OUTDIR --estimators` (bench/render_bench.cpp). "
          "RMSE over RGBA against a march of "
       << (quick ? 256 : 2048) << " steps (" << (quick ? 64 : 512)
       << " shadow steps, pow, midpoints) on the same backend; ms: kernels and the copy back, "
          "after one warm-up render.\n\n"
       << "| field | estimator | setting | ms | samples | RMSE |\n| --- | --- | --- | --- | --- | "
          "--- |\n";
    csv << "field,estimator,setting,ms,density_samples,rmse\n";
    for (int f = 0; f < 2; ++f) {
        const std::string field = f == 0 ? "grid" : "procedural";
        const DensitySpec& spec = f == 0 ? grid : proc;
        RenderJob refJob = base;
        refJob.march.steps = quick ? 256 : 2048;
        refJob.march.shadowSteps = refJob.march.steps / 4;
        refJob.march.attenuation = Attenuation::Pow;
        Image ref;
        render(spec, refJob, ref);
        struct Config {
            Estimator e;
            int steps;
            float depth;
            int spp;
        };
        std::vector<Config> configs;
        for (int n : {16, 32, 64, 128, 256}) configs.push_back({Estimator::March, n, 0.0f, 1});
        for (float d : {1.6f, 0.8f, 0.4f, 0.2f, 0.1f})
            configs.push_back({Estimator::Adaptive, 0, d, 1});
        for (Estimator e : {Estimator::Ratio, Estimator::Delta})
            for (int spp : {1, 4, 16, 64}) configs.push_back({e, 0, 0.0f, spp});
        for (const Config& c : configs) {
            RenderJob job = base;
            job.march.estimator = c.e;
            job.march.steps = c.steps > 0 ? c.steps : 1;
            job.march.shadowSteps = c.steps > 0 ? std::max(1, c.steps / 4) : 1;
            job.march.stepDepth = c.depth > 0.0f ? c.depth : 0.1f;
            job.march.spp = c.spp;
            Image image;
            render(spec, job, image);  // warm-up
            const RenderStats st = render(spec, job, image);
            const std::string setting = c.e == Estimator::March ? std::to_string(c.steps) + " steps"
                                        : c.e == Estimator::Adaptive
                                            ? fmt("depth %g", c.depth)
                                            : std::to_string(c.spp) + " spp";
            const double err = rmse(ref, image);
            md << "| " << field << " | " << estimatorName(c.e) << " | " << setting << " | "
               << fmt("%.2f", st.seconds * 1e3) << " | " << fmt("%.3g", double(st.densitySamples))
               << " | " << fmt("%.3g", err) << " |\n";
            csv << field << ',' << estimatorName(c.e) << ',' << setting << ',' << st.seconds * 1e3
                << ',' << st.densitySamples << ',' << err << '\n';
            std::fprintf(stderr, "%-10s %-8s %-10s %10.2f ms %10.3g samples RMSE %.3g\n",
                         field.c_str(), estimatorName(c.e), setting.c_str(), st.seconds * 1e3,
                         double(st.densitySamples), err);
        }
    }
    return writeTable(outDir, "estimators", md.str(), csv.str());
}

/// The transport table (see the top of the file).
int transportTable(const std::string& outDir, const DensitySpec& grid, const DensitySpec& proc,
                   bool quick)
{
    const CudaDevice dev = probeCuda();
    const auto render = [&](const DensitySpec& spec, const RenderJob& job, Image& image) {
        return renderOn(dev, spec, job, image);
    };
    // The benchmark's cloud, albedo 0.97, one light; the GPU's frame is larger.
    const int w = quick ? 96 : (dev.available ? 480 : 160),
              h = quick ? 54 : (dev.available ? 270 : 90);
    const RenderJob base = benchJob(w, h, 1);
    const double refSeconds = quick ? 2.0 : (dev.available ? 40.0 : 150.0);
    const double rowSeconds = quick ? 1.0 : (dev.available ? 10.0 : 40.0);
    std::ostringstream md, csv, rows;
    csv << "field,transport,setting,ms,density_samples,rmse,relative_rmse\n";
    std::vector<TransportPoint> points;
    std::string refNotes;
    for (int f = 0; f < 2; ++f) {
        const std::string field = f == 0 ? "grid" : "procedural";
        const DensitySpec& spec = f == 0 ? grid : proc;
        RenderJob path = base;
        path.march.transport = Transport::Path;
        path.march.bounces = 1000000;
        // The reference: the path tracer without a bounce limit, two halves of independent
        // seeds; its own RMSE is about that between the halves over 2.
        RenderJob probe = path;
        probe.march.spp = 4;
        Image image, half[2];
        render(spec, probe, image);  // warm-up
        const double t4 = std::max(1e-3, render(spec, probe, image).seconds);
        int refSpp = 64;
        while (refSpp < 65536 && 2.0 * t4 * refSpp / 4.0 <= refSeconds) refSpp *= 2;
        for (int k = 0; k < 2; ++k) {
            RenderJob r = path;
            r.march.spp = refSpp;
            r.march.seed = 1000u + uint32_t(k);
            render(spec, r, half[k]);
        }
        Image ref = half[0];
        double mean = 0.0;
        for (size_t i = 0; i < ref.rgba.size(); ++i) {
            ref.rgba[i] = 0.5f * (half[0].rgba[i] + half[1].rgba[i]);
            mean += ref.rgba[i];
        }
        mean /= double(ref.rgba.size());
        const double refError = 0.5 * rmse(half[0], half[1]);
        refNotes += " " + field + ": " + std::to_string(2 * refSpp) + " spp, its own RMSE about " +
                    fmt("%.2g", refError) + ";";
        struct Config {
            Transport transport;
            int octaves, bounces, spp;
        };
        std::vector<Config> configs{{Transport::Single, 1, 1, 1}};
        for (int k : {2, 4, 8}) configs.push_back({Transport::Octaves, k, 1, 1});
        for (int bounces : {16, 1000000})
            for (int spp : {1, 4, 16, 64, 256})
                configs.push_back({Transport::Path, 1, bounces, spp});
        for (const Config& c : configs) {
            RenderJob job = base;
            job.march.transport = c.transport;
            job.march.bounces = c.bounces;
            job.march.octaves.count = c.octaves;
            job.march.spp = c.spp;
            job.march.steps = 256;
            job.march.shadowSteps = 64;
            const std::string setting = c.transport == Transport::Single ? "256 steps"
                                        : c.transport == Transport::Octaves
                                            ? std::to_string(c.octaves) + " octaves, 256 steps"
                                            : (c.bounces >= 1000000 ? std::string("unlimited")
                                                                    : std::to_string(c.bounces)) +
                                                  " bounces, " + std::to_string(c.spp) + " spp";
            const double predicted = c.transport == Transport::Path ? t4 * c.spp / 4.0 : 0.0;
            if (predicted > rowSeconds) {
                rows << "| " << field << " | " << transportName(c.transport) << " | " << setting
                     << " | not run: about " << fmt("%.0f", predicted) << " s | - | - | - |\n";
                continue;
            }
            render(spec, job, image);  // warm-up
            const RenderStats st = render(spec, job, image);
            const double err = rmse(ref, image);
            rows << "| " << field << " | " << transportName(c.transport) << " | " << setting
                 << " | " << fmt("%.1f", st.seconds * 1e3) << " | "
                 << fmt("%.3g", double(st.densitySamples)) << " | " << fmt("%.3g", err) << " | "
                 << fmt("%.3f", err / mean) << " |\n";
            csv << field << ',' << transportName(c.transport) << ',' << setting << ','
                << st.seconds * 1e3 << ',' << st.densitySamples << ',' << err << ',' << err / mean
                << '\n';
            points.push_back({field, transportName(c.transport), setting, st.seconds * 1e3, err});
            std::fprintf(stderr, "%-10s %-8s %-28s %10.1f ms RMSE %.3g\n", field.c_str(),
                         transportName(c.transport), setting.c_str(), st.seconds * 1e3, err);
        }
    }
    // Paths per second: the grid at 1920x1080, 16 bounces, 1 spp (the CPU at 1/16 of the
    // pixels: its rate per path is the frame's).
    std::ostringstream speed;
    speed << "| backend | resolution | bounces | spp | ms | M paths/s | G samples/s |\n"
          << "| --- | --- | --- | --- | --- | --- | --- |\n";
    double gpuRate = 0.0, cpuRate = 0.0;
    for (int onGpu = dev.available ? 1 : 0; onGpu >= 0; --onGpu) {
        RenderJob job = benchJob(onGpu ? 1920 : 480, onGpu ? 1080 : 270, 1);
        if (quick) job.width /= 4, job.height /= 4;
        job.march.transport = Transport::Path;
        job.march.bounces = 16;
        Image image;
        const auto once = [&] {
            return onGpu ? renderCuda(grid, job, image) : renderCpu(grid, job, image);
        };
        once();  // warm-up
        RenderStats st = once();
        for (int rep = 1; rep < 3 && onGpu; ++rep) {
            const RenderStats again = once();
            if (again.seconds < st.seconds) st = again;
        }
        const double paths = double(job.width) * job.height / st.seconds;
        (onGpu ? gpuRate : cpuRate) = paths;
        speed << "| " << (onGpu ? "GPU" : "CPU") << " | " << job.width << "x" << job.height
              << " | 16 | 1 | " << fmt("%.1f", st.seconds * 1e3) << " | "
              << fmt("%.2f", paths / 1e6) << " | "
              << fmt("%.2f", double(st.densitySamples) / st.seconds / 1e9) << " |\n";
    }
    md << "# Transport: time and error\n\n"
       << utcNow() << ", " << backendName(dev) << ", " << w << "x" << h
       << ", the benchmark's cloud (albedo 0.97, g 0.4) under one directional light. Written by "
          "`vdbmarch_bench OUTDIR --transport` (bench/render_bench.cpp). RMSE over RGBA against "
          "the path tracer without a bounce limit at many samples (two halves of independent "
          "seeds averaged;"
       << refNotes
       << " relative: over the reference's mean); ms: one render after a warm-up. The single "
          "and octaves rows march 256 steps with 64-step shadows.\n\n"
       << "| field | transport | setting | ms | samples | RMSE | relative |\n"
       << "| --- | --- | --- | --- | --- | --- | --- |\n"
       << rows.str() << "\n"
       << speed.str();
    if (gpuRate > 0.0 && cpuRate > 0.0)
        md << "\nGPU/CPU, paths per second: " << fmt("%.0fx", gpuRate / cpuRate) << "\n";
    const std::string where = backendName(dev) + ", " + std::to_string(w) + "x" + std::to_string(h);
    try {
        writeTextFile(outDir + "/transport.svg", chartSvg(transportChart(points, where)));
    } catch (const std::exception& e) {
        std::fprintf(stderr, "vdbmarch_bench: %s\n", e.what());
        return 1;
    }
    return writeTable(outDir, "transport", md.str(), csv.str());
}

}  // namespace

int main(int argc, char** argv)
{
    startIsolatedReaders();  // before TBB or CUDA start threads
    const char* usage =
        "usage: vdbmarch_bench OUTDIR [--quick] [--no-cpu] [--grid FILE] "
        "[--max-seconds S] [--gpu-row-seconds S] [--cpu-row-seconds S] "
        "[--estimators] [--skip-table] [--transport]\n";
    if (argc >= 2 && (!std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h"))) {
        std::fputs(usage, stdout);
        return 0;
    }
    if (argc < 2 || argv[1][0] == '-') {
        // An option where OUTDIR belongs would otherwise become a results folder of that name.
        std::fputs(usage, stderr);
        return 2;
    }
    const std::string outDir = argv[1];
    bool quick = false, cpu = true, estimators = false, skipping = false, transports = false;
    double maxSeconds = 420.0, gpuRowSeconds = 0.0, cpuRowSeconds = 0.0;
    std::string gridPath = "data/grids/cloud.vdb";
    for (int i = 2; i < argc; ++i) {
        if (!std::strcmp(argv[i], "--quick"))
            quick = true;
        else if (!std::strcmp(argv[i], "--estimators"))
            estimators = true;
        else if (!std::strcmp(argv[i], "--skip-table"))
            skipping = true;
        else if (!std::strcmp(argv[i], "--transport"))
            transports = true;
        else if (!std::strcmp(argv[i], "--no-cpu"))
            cpu = false;

        else if (!std::strcmp(argv[i], "--grid") && i + 1 < argc)
            gridPath = argv[++i];
        else if ((!std::strcmp(argv[i], "--max-seconds") ||
                  !std::strcmp(argv[i], "--gpu-row-seconds") ||
                  !std::strcmp(argv[i], "--cpu-row-seconds")) &&
                 i + 1 < argc) {
            char* end = nullptr;
            const double seconds = std::strtod(argv[i + 1], &end);
            if (end == argv[i + 1] || *end || !(seconds >= 0.0) || !std::isfinite(seconds)) {
                std::fprintf(stderr,
                             "vdbmarch_bench: %s wants a number of seconds >= 0, not '%s'\n",
                             argv[i], argv[i + 1]);
                return 2;
            }
            (!std::strcmp(argv[i], "--max-seconds")       ? maxSeconds
             : !std::strcmp(argv[i], "--gpu-row-seconds") ? gpuRowSeconds
                                                          : cpuRowSeconds) = seconds;
            ++i;
        } else {
            std::fprintf(stderr, "vdbmarch_bench: unknown argument '%s'\n", argv[i]);
            return 2;
        }
    }
    std::error_code made;
    std::filesystem::create_directories(outDir, made);
    if (made) {
        std::fprintf(stderr, "vdbmarch_bench: %s: %s\n", outDir.c_str(), made.message().c_str());
        return 1;
    }
    // The copy table needs no grid.
    const auto benchStart = std::chrono::steady_clock::now();
    const CudaDevice dev = probeCuda();
    if (!dev.available)
        std::fprintf(stderr, "vdbmarch_bench: %s: GPU columns stay empty\n", dev.reason.c_str());

    std::shared_ptr<LoadedGrid> grid;
    try {
        grid = loadGrid(gridPath);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "vdbmarch_bench: %s\n", e.what());
        return 1;
    }
    DensitySpec gridSpec;
    gridSpec.hasGrid = true;
    gridSpec.grid = makeGridField(*grid, 1.0f, true);
    gridSpec.gridOwner = grid;
    const DensitySpec proc = proceduralCloud();
    if (estimators) return estimatorTable(outDir, gridSpec, proc, quick);
    if (skipping) return skipTable(outDir, *grid, quick);
    if (transports) return transportTable(outDir, gridSpec, proc, quick);

    // The sweep's header: the device's copy rates (the other tables do not use them).
    const double bandwidth = dev.available ? measureCudaBandwidth() : 0.0;
    const int cores = int(std::thread::hardware_concurrency());

    struct Res {
        int w, h;
    };
    // Each configuration first renders at 1/16 of its pixels (GPU; 1/256 on the CPU): that is
    // the warm-up, and its time predicts the full render's. A full render predicted to take
    // longer than these is not run (its row says so), nor is anything once the whole
    // benchmark passes --max-seconds: every row is a measurement, never an extrapolation.
    // --gpu-row-seconds raises the GPU's (to measure the seed-paper worst case on the grid),
    // --cpu-row-seconds the CPU's (for GPU/CPU ratios of heavier rows).
    const double gpuMaxRun = gpuRowSeconds > 0.0 ? gpuRowSeconds : (quick ? 1.0 : 6.0);
    const double cpuMaxRun = cpuRowSeconds > 0.0 ? cpuRowSeconds : (quick ? 1.0 : 4.0);

    std::vector<Row> rows;
    std::map<std::string, double> cpuRate;  // slowest CPU samples/s seen, per field
    const std::string date = utcNow();
    // Rewritten after every row, so a run cut short still leaves its results.
    const auto writeResults = [&]() {
        std::ofstream csv(outDir + "/render-bench.csv");
        csv << "field,resolution,steps,shadow_steps,lights,strategy,gpu_ms,gpu_kernel_ms,"
               "gpu_launch_ms,gpu_copy_ms,cpu_ms,density_samples,shadow_samples,"
               "gpu_gsamples_per_s,gpu_cpu_ratio,registers,local_bytes,occupancy,note\n";
        std::ostringstream md;
        md << "# Render benchmark\n\n"
           << date << ", GPU: " << (dev.available ? dev.name : "none (" + dev.reason + ")")
           << (bandwidth > 0 ? ", device-to-device copy " + fmt("%.0f", bandwidth) + " GB/s" : "")
           << ", CPU: " << cores
           << " threads. Written by `vdbmarch_bench` (bench/render_bench.cpp). GPU ms: kernels "
              "and the copy back, after a warm-up render at 1/16 of the pixels (best of three "
              "under "
              "0.5 s); kernel ms: the kernels alone (CUDA events), of the same render; copy ms: "
              "the frame's copy back after them (the CSV also has the host's time issuing the "
              "launches); samples: density look-ups, primary + shadow; regs/spill/occ: the "
              "kernel's registers per thread, local memory bytes per thread, theoretical "
              "occupancy.\n\n"
           << "| field | res | steps | shadow | lights | strategy | GPU ms | kernel ms | copy ms | "
              "CPU ms | samples | GPU G samples/s | GPU/CPU | regs/spill/occ | note |\n"
           << "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- "
              "| --- |\n";
        for (const Row& r : rows) {
            const double gs = r.gpuMs > 0 ? double(r.samples) / (r.gpuMs * 1e-3) / 1e9 : 0.0;
            const double ratio = r.gpuMs > 0 && r.cpuMs > 0 ? r.cpuMs / r.gpuMs : 0.0;
            csv << r.field << ',' << r.res << ',' << r.steps << ',' << r.shadow << ',' << r.lights
                << ',' << r.strategy << ',' << r.gpuMs << ',' << r.kernelMs << ',' << r.launchMs
                << ',' << r.copyMs << ',' << r.cpuMs << ',' << r.samples << ',' << r.shadowSamples
                << ',' << gs << ',' << ratio << ',' << r.registers << ',' << r.localBytes << ','
                << r.occupancy << ',' << csvField(r.note) << '\n';
            md << "| " << r.field << " | " << r.res << " | " << r.steps << " | " << r.shadow
               << " | " << r.lights << " | " << r.strategy << " | "
               << (r.gpuMs > 0 ? fmt("%.2f", r.gpuMs) : "-") << " | "
               << (r.kernelMs > 0 ? fmt("%.2f", r.kernelMs) : "-") << " | "
               << (r.copyMs > 0 ? fmt("%.2f", r.copyMs) : "-") << " | "
               << (r.cpuMs > 0 ? fmt("%.1f", r.cpuMs) : "-") << " | "
               << (r.samples ? fmt("%.3g", double(r.samples)) : "-") << " | "
               << (gs > 0 ? fmt("%.1f", gs) : "-") << " | "
               << (ratio > 0 ? fmt("%.0fx", ratio) : "-") << " | "
               << (r.registers ? std::to_string(r.registers) + "/" + std::to_string(r.localBytes) +
                                     "/" + fmt("%.0f%%", r.occupancy * 100)
                               : "-")
               << " | " << r.note << " |\n";
        }
        std::ofstream(outDir + "/render-bench.md") << md.str();
        return md.str();
    };

    auto run = [&](const std::string& fieldName, const DensitySpec& spec, Res r, int steps,
                   int shadow, int lights, ShadowStrategy strategy, const std::string& note) {
        RenderJob job = benchJob(r.w, r.h, lights);
        job.march.steps = steps;
        job.march.shadowSteps = shadow;
        Row row{fieldName,
                std::to_string(r.w) + "x" + std::to_string(r.h),
                strategyLabel(strategy, job.stepLanes),
                note,
                steps,
                shadow,
                lights};
        const auto sized = [&](int divisor) {
            RenderJob j = job;
            j.width = std::max(8, r.w / divisor);
            j.height = std::max(8, r.h / divisor);
            return j;
        };
        const auto scaleUp = [&](int divisor) {
            const RenderJob j = sized(divisor);
            return double(r.w) * r.h / (double(j.width) * j.height);
        };
        std::string skipped;
        double probeSamples = 0.0;  // a skipped GPU row's samples, from its probe
        if (since(benchStart) > maxSeconds) {
            row.note += (row.note.empty() ? "" : "; ") + std::string("not run: --max-seconds");
            rows.push_back(row);
            return;
        }
        Image image;
        if (dev.available) {
            // The probe's time scales by waves of resident threads, not by pixels: a probe
            // smaller than the device runs in about the time of its slowest thread (480x360
            // at 10000 steps was predicted at 7 s by pixels and took 0.21 s). A kernel's first
            // launch also pays its loading, so a probe that predicts a skip is taken again,
            // unless it predicts ten times the limit (such probes took 10 s apiece).
            const int lanes = planShadows(spec, job, strategy, dev.multiprocessors).lanes;
            const auto predict = [&](const RenderStats& probe) {
                const double resident =
                    std::max(1.0, probe.occupancy * 2048.0 * std::max(1, dev.multiprocessors));
                const RenderJob small = sized(4);
                const auto waves = [&](double pixels) {
                    return std::max(1.0, pixels * lanes / resident);
                };
                return probe.seconds * waves(double(r.w) * r.h) /
                       waves(double(small.width) * small.height);
            };
            RenderStats probe = renderCuda(spec, sized(4), image, strategy);
            double predicted = predict(probe);
            if (predicted > gpuMaxRun && predicted < 10 * gpuMaxRun) {
                probe = renderCuda(spec, sized(4), image, strategy);
                predicted = predict(probe);
            }
            if (predicted > gpuMaxRun) {
                skipped = "GPU not run: about " + fmt("%.0f", predicted) + " s";
                // The CPU's prediction below reads the samples the full frame would take.
                probeSamples = double(probe.densitySamples) * scaleUp(4);
            } else {
                job.width = r.w, job.height = r.h;
                // Renders under half a second: the best of three (one render alone varies by
                // up to 2x).
                RenderStats s = renderCuda(spec, job, image, strategy);
                for (int rep = 1; rep < 3 && s.seconds < 0.5; ++rep) {
                    const RenderStats again = renderCuda(spec, job, image, strategy);
                    if (again.seconds < s.seconds) s = again;
                }
                row.gpuMs = s.seconds * 1e3;
                row.kernelMs = s.kernelSeconds * 1e3;
                row.launchMs = s.launchSeconds * 1e3;
                row.copyMs = s.copySeconds * 1e3;
                row.samples = s.densitySamples;
                row.shadowSamples = s.shadowSamples;
                row.registers = s.registers;
                row.localBytes = s.localBytes;
                row.occupancy = s.occupancy;
            }
        }
        if (cpu && strategy == ShadowStrategy::Inline) {
            // The GPU's sample count over the CPU's slowest rate yet bounds a long CPU render
            // without a probe; otherwise a probe at 1/256 of the pixels predicts it.
            double& rate = cpuRate[fieldName];
            const double samples = row.samples ? double(row.samples) : probeSamples;
            double predicted = samples > 0 && rate > 0 ? samples / rate : 0.0;
            if (predicted < 3 * cpuMaxRun) {
                const RenderStats probe = renderCpu(spec, sized(16), image);
                predicted = probe.seconds * scaleUp(16);
            }
            if (predicted > cpuMaxRun) {
                skipped += (skipped.empty() ? "" : "; ") + std::string("CPU not run: about ") +
                           fmt("%.0f", predicted) + " s";
            } else {
                job.width = r.w, job.height = r.h;
                const RenderStats s = renderCpu(spec, job, image);
                row.cpuMs = s.seconds * 1e3;
                const double r = double(s.densitySamples) / std::max(1e-9, s.seconds);
                rate = rate > 0 ? std::min(rate, r) : r;
                if (!dev.available)
                    row.samples = s.densitySamples, row.shadowSamples = s.shadowSamples;
            }
        }
        if (!skipped.empty()) row.note += (row.note.empty() ? "" : "; ") + skipped;
        rows.push_back(row);
        writeResults();
        std::fprintf(stderr,
                     "[%5.0f s] %-10s %-9s steps %5d shadow %3d lights %2d %-9s gpu %10.2f ms  "
                     "cpu %10.2f ms %8.2f G samples/s regs %d %s\n",
                     since(benchStart), row.field.c_str(), row.res.c_str(), steps, shadow, lights,
                     row.strategy.c_str(), row.gpuMs, row.cpuMs,
                     row.gpuMs > 0 ? double(row.samples) / (row.gpuMs * 1e-3) / 1e9 : 0.0,
                     row.registers, row.note.c_str());
    };

    // The rows the targets are about come first, in case the time limit cuts the sweep.
    for (int field = 0; field < 2; ++field) {
        const std::string name = field == 0 ? "grid" : "procedural";
        const DensitySpec& spec = field == 0 ? gridSpec : proc;
        // The seed paper's worst case: 480x360, 10000 primary steps, 10-step shadows, one light.
        for (ShadowStrategy st : {ShadowStrategy::Inline, ShadowStrategy::PerStep})
            run(name, spec, Res{480, 360}, 10000, 10, 1, st, "seed-paper worst case");
        run(name, spec, Res{1920, 1080}, 1000, 0, 0, ShadowStrategy::Inline, "no lights");
    }
    // Shadow strategies over 1, 2, 4, 8, 32 lights.
    for (int lights : {1, 2, 4, 8, 32})
        for (ShadowStrategy st : {ShadowStrategy::Inline, ShadowStrategy::PerLight})
            if (lights > 1 || st == ShadowStrategy::Inline)
                run("grid", gridSpec, Res{1920, 1080}, 100, 10, lights, st, "strategy sweep");
    const std::vector<Res> resolutions =
        quick ? std::vector<Res>{{480, 270}} : std::vector<Res>{{480, 270}, {1920, 1080}};
    const std::vector<int> stepsList =
        quick ? std::vector<int>{10, 100} : std::vector<int>{10, 100, 1000, 10000};
    for (int field = 0; field < 2; ++field) {
        const std::string name = field == 0 ? "grid" : "procedural";
        const DensitySpec& spec = field == 0 ? gridSpec : proc;
        for (Res r : resolutions)
            for (int steps : stepsList)
                for (int shadow : {0, 10, 100})
                    for (int lights : {1, 4, 32}) {
                        if (shadow == 0 && lights > 1)
                            continue;  // no shadow work: lights only add phase terms
                        run(name, spec, r, steps, shadow, lights, ShadowStrategy::Inline, "");
                        if (lights > 1 && shadow > 0)
                            run(name, spec, r, steps, shadow, lights, ShadowStrategy::PerLight, "");
                        // Per-step where the pixels alone leave the device idle.
                        if (shadow > 0 && r.w * r.h <= 480 * 270)
                            run(name, spec, r, steps, shadow, lights, ShadowStrategy::PerStep, "");
                    }
    }

    std::printf("%s", writeResults().c_str());
    return 0;
}
