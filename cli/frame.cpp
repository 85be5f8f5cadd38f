#include "cli/frame.h"

#include "cli/image_io.h"
#include "cli/layers.h"
#include "cli/progress.h"

#include <unistd.h>
#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <stdexcept>

namespace vdbm {

void printWarnings(const std::string& file, const std::vector<std::string>& warnings, bool quiet)
{
    if (quiet) return;
    for (const std::string& w : warnings)
        std::fprintf(stderr, "vdbmarch: warning: %s: %s\n", file.c_str(), w.c_str());
}

void addFrameOutputs(OutputFiles& outputs, const RenderOptions& o)
{
    outputs.add(o.output, "--output");
    if (!o.png.empty()) outputs.add(o.png, "--png");
    if (!o.statsJson.empty()) outputs.add(o.statsJson, "--stats-json");
}

Scene loadFrame(const RenderOptions& o, int frame, RunTimes& times)
{
    const auto start = std::chrono::steady_clock::now();
    Scene scene = loadInput(o, frame);
    printWarnings(o.input, scene.warnings, o.quiet);
    if (scene.mesh && !o.quiet)
        std::fprintf(stderr,
                     "vdbmarch: bounded by a mesh of %zu triangles (BVH of %zu nodes, depth %d)\n",
                     scene.meshReport.triangles, scene.mesh->nodes.size(), scene.mesh->depth);
    printWarnings(o.input, prepareScene(o, scene), o.quiet);
    times.load = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return scene;
}

void publishFrame(OutputFiles& outputs, const RenderOptions& o, const Scene& scene,
                  const Image& image, const RenderStats& stats, RunTimes& times,
                  const std::string& extraStats)
{
    const auto start = std::chrono::steady_clock::now();
    const ExrMetadata metadata = renderMetadata(scene, stats);
    outputs.write(o.output,
                  [&](const std::string& file) { writeExr(file, image, scene.layers, &metadata); });
    if (!o.png.empty())
        outputs.write(o.png,
                      [&](const std::string& file) { writePng(file, image, scene.exposure); });
    times.write = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (!o.statsJson.empty())
        outputs.write(o.statsJson, [&](const std::string& file) {
            std::string text = statsJson(stats, scene, times);
            if (!extraStats.empty()) {
                nlohmann::json j = nlohmann::json::parse(text);
                j.update(nlohmann::json::parse(extraStats));
                text = j.dump(2) + "\n";
            }
            writeTextFile(file, text);
        });
    outputs.publish();
    if (o.quiet) return;
    if (scene.grid) {
        const LoadPhases& p = scene.grid->phases;
        std::fprintf(stderr,
                     "vdbmarch: loaded in %.3f s (validate %.3f, read %.3f, sanitize %.3f, "
                     "convert %.3f, tables %.3f); grid %.1f MiB, tables %.1f MiB\n",
                     times.load, p.validate, p.read, p.sanitize, p.convert, p.tables,
                     double(p.gridBytes) / (1 << 20),
                     double(p.majorantBytes + p.brickBytes) / (1 << 20));
    }
    std::fprintf(stderr, "vdbmarch: %s (%dx%d, %s, %s) in %.3f s, %.1f M samples/s\n",
                 o.output.c_str(), image.width, image.height, stats.backend.c_str(),
                 stats.device.c_str(), stats.seconds,
                 stats.seconds > 0 ? 1e-6 * double(stats.densitySamples) / stats.seconds : 0.0);
    if (stats.backend == "cuda")
        std::fprintf(stderr, "vdbmarch: device memory %.1f MiB, uploaded in %.3f s%s\n",
                     double(stats.deviceBytes) / (1 << 20), stats.uploadSeconds,
                     stats.uploadedAhead ? " (ahead of the render)" : "");
    if (!o.png.empty()) std::fprintf(stderr, "vdbmarch: preview %s\n", o.png.c_str());
}

PreparedFrame prepareFrame(const RenderOptions& o, int frame)
{
    PreparedFrame p;
    p.options = o;
    p.frame = frame;
    try {
        // Every output is checked before any work, and all are published together at the end.
        p.outputs = std::make_unique<OutputFiles>();
        addFrameOutputs(*p.outputs, o);
        p.scene.emplace(loadFrame(o, frame, p.times));
    } catch (...) {
        p.error = std::current_exception();
    }
    return p;
}

void renderFrame(const RenderOptions& o, int frame, const ProgressFn& progress)
{
    PreparedFrame prepared = prepareFrame(o, frame);
    renderPreparedFrame(prepared, progress);
}

void renderPreparedFrame(PreparedFrame& prepared, const ProgressFn& progress)
{
    if (prepared.error) std::rethrow_exception(prepared.error);
    const RenderOptions& o = prepared.options;
    OutputFiles& outputs = *prepared.outputs;
    RunTimes& times = prepared.times;
    Scene& scene = *prepared.scene;
    Image image;
    RenderStats stats;
    {
        std::optional<ProgressBar> bar;
        if (!progress) bar.emplace("rendering", !o.quiet);
        const ProgressFn report = progress ? progress : [&](double f) { bar->update(f); };
        const auto begun = std::chrono::steady_clock::now();
        auto printed = begun;
        const bool tty = ::isatty(2);
        const PassFn passDone = [&](int done, int total, double noise) {
            const auto now = std::chrono::steady_clock::now();
            const double spent = std::chrono::duration<double>(now - begun).count();
            double fraction = double(done) / total;
            if (o.timeLimit > 0.0) fraction = std::max(fraction, spent / o.timeLimit);
            char note[96];
            std::snprintf(note, sizeof note, "%d/%d spp, noise %.2f%%", done, total, noise * 100.0);
            if (bar && tty) {
                bar->update(std::min(1.0, fraction), note);
            } else if (o.passes && !o.quiet &&
                       (done == total || now - printed >= std::chrono::seconds(1))) {
                std::fprintf(stderr, "vdbmarch: %s (%.1f s)\n", note, spent);
                printed = now;
            }
        };
        stats = renderScene(o, scene, image, report, passDone);
    }
    publishFrame(outputs, o, scene, image, stats, times);
}

FrameRange parseFrames(const std::string& text)
{
    FrameRange r;
    char tail = 0;
    const auto bad = [&] {
        return std::invalid_argument("--frames: '" + text +
                                     "' is not a frame range (A, A-B or A-B:STEP, frames >= 0)");
    };
    if (std::sscanf(text.c_str(), "%d-%d:%d%c", &r.first, &r.last, &r.step, &tail) == 3) {
    } else if (std::sscanf(text.c_str(), "%d-%d%c", &r.first, &r.last, &tail) == 2) {
        r.step = 1;
    } else if (std::sscanf(text.c_str(), "%d%c", &r.first, &tail) == 1) {
        r.last = r.first, r.step = 1;
    } else {
        throw bad();
    }
    if (r.first < 0 || r.last < r.first || r.step < 1 || r.count() > 1000000) throw bad();
    return r;
}

FrameRange sequenceFrames(const RenderOptions& o)
{
    const FrameRange range = parseFrames(o.frames);
    for (const std::string* out : {&o.output, &o.png, &o.statsJson})
        if (!out->empty() && !hasFramePattern(*out))
            throw std::invalid_argument(*out +
                                        ": a sequence's outputs need a frame number "
                                        "pattern (e.g. %04d)");
    if (isGridFile(o.input) && !hasFramePattern(o.input))
        throw std::invalid_argument(o.input +
                                    ": a sequence of grid files needs a frame number "
                                    "pattern (e.g. smoke.%04d.vdb)");
    return range;
}

RenderOptions frameOptions(const RenderOptions& o, int frame)
{
    RenderOptions f = o;
    f.input = withFrame(o.input, frame);
    f.output = withFrame(o.output, frame);
    f.png = withFrame(o.png, frame);
    f.statsJson = withFrame(o.statsJson, frame);
    f.quiet = true;
    return f;
}

bool frameComplete(const RenderOptions& o)
{
    namespace fs = std::filesystem;
    try {
        readExr(o.output);
    } catch (const std::exception&) {
        return false;
    }
    return (o.png.empty() || fs::exists(o.png)) && (o.statsJson.empty() || fs::exists(o.statsJson));
}

}  // namespace vdbm
