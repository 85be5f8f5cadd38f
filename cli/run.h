// A render run as the command line and the Python module both do it: the options by the flags'
// names, the scene they name with the options applied and checked, the render on the backend
// they pick, and the run's statistics as JSON.
#pragma once

#include "cli/scene.h"
#include "march/passes.h"

#include <optional>
#include <string>
#include <vector>

namespace vdbm {

/// The render command's options, as the command line spells them (cli/main.cpp lists them).
struct RenderOptions {
    std::string input, output, png, statsJson;
    std::string resolution, attenuation, estimator, camera, translate, lookat, up;
    std::string transport, environment, msApprox;
    std::string aov;  ///< EXR layers beside RGBA (cli/layers.h), comma separated
    std::optional<int> steps, shadowSteps, spp, seed, bounces, envSamples;
    std::optional<float> fov, frame, exposure, cutoff, roulette, shadowRoulette, minDensity,
        stepDepth;
    bool passes = false;     ///< --progress: the samples in passes, with the running noise
    double timeLimit = 0.0;  ///< --time-limit: passes until this many seconds are spent
    std::optional<float> stepVoxels, shadowStepVoxels;
    std::string gridName;
    std::string backend = "auto", shadowStrategy = "auto";
    bool jitter = false, quiet = false, nanToZero = false, noSkip = false;
    bool force = false;  ///< render what the work estimate refuses
    int threads = 0;
    int stepLanes = 8;
    std::string frames;     ///< a sequence: "A", "A-B" or "A-B:STEP" (empty: one frame)
    bool resume = false;    ///< a sequence: keep frames whose outputs are already complete
    bool loadAhead = true;  ///< a sequence: load the next frame while the current one renders
};

/// Whether a path names a grid file (.vdb, .nvdb) rather than a scene.
bool isGridFile(const std::string& path);

/// How the options read grids; `frame` >= 0 fills a sequence's file pattern.
SceneOptions sceneOptionsFor(const RenderOptions& o, int frame = -1);

/// The scene o.input names: a scene file, or a bare grid file (sceneForGrid, --grid picking its
/// grid). Throws SceneError, VolumeError or std::invalid_argument.
Scene loadInput(const RenderOptions& o, int frame = -1);

/// Applies the options that override a scene's settings. Throws std::invalid_argument naming
/// the flag.
void applyOverrides(const RenderOptions& o, Scene& scene);

/// Makes a loaded scene ready to render: the overrides, `--transport auto` decided (said on
/// stderr unless quiet), the job validated and its work estimated. Returns the work estimate's
/// warnings; throws std::invalid_argument prefixed with o.input where the job cannot run (or
/// is refused as absurd without --force).
std::vector<std::string> prepareScene(const RenderOptions& o, Scene& scene);

/// Uploads a prepared scene to the CUDA device ahead of its render (scene.upload), where
/// o.backend renders it there and the device has room for it twice over (once more for a frame
/// rendering beside it): a sequence uploads the next frame while the current one renders.
/// Where it cannot, or the upload fails, the render uploads the scene itself. Never throws.
void uploadAhead(const RenderOptions& o, Scene& scene);

/// Renders a prepared scene on the backend o.backend picks (auto: CUDA where a device is,
/// said on stderr unless quiet): in passes with `passDone` after each (o.passes,
/// o.timeLimit), else at once with `progress`. Throws std::runtime_error where the host cannot
/// hold the frame, or the backend fails.
RenderStats renderScene(const RenderOptions& o, Scene& scene, Image& image,
                        const ProgressFn& progress, const PassFn& passDone = {});

/// The run's phases outside the render: wall seconds.
struct RunTimes {
    double load = 0;   ///< the scene and its files, up to a render-ready density
    double write = 0;  ///< the EXR (and PNG) written
};

/// The statistics of a render (`--stats-json`), as JSON text.
std::string statsJson(const RenderStats& stats, const Scene& scene, const RunTimes& times);

}  // namespace vdbm
