// `vdbmarch sweep`: what each shortcut costs in accuracy and buys in speed, on one scene.
#pragma once

#include "cli/scene.h"

#include <string>
#include <vector>

namespace vdbm {

struct SweepOptions {
    std::vector<int> steps{8, 16, 32, 64, 128};
    std::vector<Attenuation> attenuations{Attenuation::Incremental, Attenuation::Powf,
                                          Attenuation::Pow, Attenuation::OpticalDepth};
    std::vector<bool> jitter{false, true};
    int referenceSteps = 0;  ///< 0: 8 x the largest of `steps`
    int width = 0, height = 0;  ///< 0: the scene's
    int threads = 0;
    std::string outDir = "out/sweep";
    bool quiet = false;
};

struct SweepRun {
    int steps = 0;
    Attenuation attenuation = Attenuation::Incremental;
    bool jitter = false;
    double seconds = 0.0;
    uint64_t samples = 0;
    double rmse = 0.0, maxError = 0.0, psnr = 0.0;
    bool pareto = false;  ///< no other run is both faster and more accurate
};

/// Renders the reference (the `pow` variant, double precision, referenceSteps primary steps and
/// shadow steps scaled alike) and every (steps x attenuation x jitter) run on the CPU; errors
/// are over the RGBA values of all pixels. Writes sweep.csv, sweep.md and (with PNG support)
/// sweep.png into outDir; returns the runs.
std::vector<SweepRun> runSweep(const Scene& scene, const SweepOptions& options);

}  // namespace vdbm
