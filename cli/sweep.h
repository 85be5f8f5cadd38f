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
    /// Estimators compared: march runs over `steps`, adaptive over `stepDepths` (both times
    /// attenuations x jitter), ratio and delta tracking over `spp`.
    std::vector<Estimator> estimators{Estimator::March};
    std::vector<float> stepDepths{0.8f, 0.4f, 0.2f, 0.1f, 0.05f};
    std::vector<int> spp{1, 4, 16, 64};
    int referenceSteps = 0;     ///< 0: 8 x the largest of `steps`
    int width = 0, height = 0;  ///< 0: the scene's
    int threads = 0;
    std::string outDir = "out/sweep";
    bool quiet = false;
};

struct SweepRun {
    Estimator estimator = Estimator::March;
    int steps = 0;        ///< march
    float stepDepth = 0;  ///< adaptive
    int spp = 1;
    Attenuation attenuation = Attenuation::Incremental;
    bool jitter = false;
    double seconds = 0.0;
    uint64_t samples = 0;
    double rmse = 0.0, maxError = 0.0, psnr = 0.0;
    bool pareto = false;  ///< no other run is both faster and more accurate
};

/// Renders the reference (the `pow` variant, double precision, referenceSteps primary steps and
/// shadow steps scaled alike, the scene's spp) and every run on the CPU: march (steps x
/// attenuation x jitter), adaptive (step depths x attenuation x jitter), ratio and delta
/// tracking (spp); errors are over the RGBA values of all pixels. Writes sweep.csv, sweep.md and
/// sweep.svg (a chart of error against time) into outDir; returns the runs.
std::vector<SweepRun> runSweep(const Scene& scene, const SweepOptions& options);

}  // namespace vdbm
