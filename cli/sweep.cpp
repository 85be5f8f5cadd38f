#include "cli/sweep.h"

#include "cli/charts.h"
#include "cli/image_io.h"
#include "cli/outputs.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

namespace vdbm {

namespace {

/// "march 32 optical-depth + jitter", "adaptive 0.1 pow", "ratio 16 spp".
std::string label(const SweepRun& r)
{
    char buf[96];
    if (isTracking(r.estimator))
        std::snprintf(buf, sizeof buf, "%s %d spp", estimatorName(r.estimator), r.spp);
    else if (r.estimator == Estimator::Adaptive)
        std::snprintf(buf, sizeof buf, "adaptive %g %s%s", r.stepDepth,
                      attenuationName(r.attenuation), r.jitter ? " + jitter" : "");
    else
        std::snprintf(buf, sizeof buf, "march %d %s%s", r.steps, attenuationName(r.attenuation),
                      r.jitter ? " + jitter" : "");
    return buf;
}

/// Tracking is unbiased and plays its own roulette: none of the march's shortcuts or roulettes.
void unbiasedTracking(MarchSettings& m)
{
    m.cutoff = m.minDensity = m.roulette = m.shadowRoulette = 0.0f;
}

}  // namespace

std::vector<SweepRun> runSweep(const Scene& scene, const SweepOptions& o)
{
    // The outputs are checked before the runs and published together after them.
    std::filesystem::create_directories(o.outDir);
    OutputFiles outputs;
    const std::string csvFile = o.outDir + "/sweep.csv", mdFile = o.outDir + "/sweep.md",
                      svgFile = o.outDir + "/sweep.svg";
    for (const std::string* f : {&csvFile, &mdFile, &svgFile}) outputs.add(*f);
    RenderJob base = scene.job;
    if (o.width > 0) base.width = o.width, base.height = o.height;
    // Steps are what the sweep varies: step sizes given by the scene would override them.
    base.march.stepSize = 0.0f;
    base.march.shadowStepSize = 0.0f;
    const int maxSteps = *std::max_element(o.steps.begin(), o.steps.end());
    const int refSteps = o.referenceSteps > 0 ? o.referenceSteps : 8 * maxSteps;
    const double shadowRatio =
        base.march.steps > 0 ? double(base.march.shadowSteps) / base.march.steps : 0.25;
    const auto shadowFor = [&](int steps) {
        return base.march.shadowSteps > 0 ? std::max(1, int(std::lround(steps * shadowRatio))) : 0;
    };
    RenderJob refJob = base;
    refJob.march.steps = refSteps;
    refJob.march.shadowSteps = shadowFor(refSteps);
    refJob.march.attenuation = Attenuation::Pow;
    refJob.march.estimator = Estimator::March;
    refJob.march.jitter = false;
    refJob.march.roulette = refJob.march.shadowRoulette = 0.0f;  // a reference without noise
    validateJob(refJob);
    // Every estimator's job is checked before the reference is spent (delta needs grey media).
    for (Estimator e : o.estimators) {
        RenderJob job = base;
        job.march.estimator = e;
        if (isTracking(e)) unbiasedTracking(job.march);
        if (e == Estimator::Adaptive) job.march.stepDepth = o.stepDepths.front();
        try {
            validateJob(job);
        } catch (const std::invalid_argument& err) {
            throw std::invalid_argument(std::string("sweep: ") + estimatorName(e) + ": " +
                                        err.what());
        }
    }
    if (!o.quiet)
        std::fprintf(stderr, "vdbmarch: sweep: reference (%d steps, %d shadow steps, pow)\n",
                     refSteps, refJob.march.shadowSteps);
    Image ref;
    renderCpu(scene.density, refJob, ref, {}, o.threads);

    std::vector<SweepRun> runs;
    const auto run = [&](RenderJob job, SweepRun r) {
        job.march.estimator = r.estimator;
        job.march.attenuation = r.attenuation;
        job.march.jitter = r.jitter;
        if (r.estimator == Estimator::March) {
            job.march.steps = r.steps;
            job.march.shadowSteps = shadowFor(r.steps);
        } else if (r.estimator == Estimator::Adaptive) {
            job.march.stepDepth = r.stepDepth;
        } else {
            job.march.spp = r.spp;
            unbiasedTracking(job.march);
        }
        Image img;
        const RenderStats st = renderCpu(scene.density, job, img, {}, o.threads);
        r.seconds = st.seconds;
        r.samples = st.densitySamples;
        const ImageDifference d = compareImages(ref, img);
        r.rmse = d.rmse;
        r.maxError = d.maxError;
        r.psnr = d.psnr;
        runs.push_back(r);
        if (!o.quiet)
            std::fprintf(stderr, "vdbmarch: sweep: %-30s %8.3f s  RMSE %.3g\n", label(r).c_str(),
                         r.seconds, r.rmse);
    };
    for (Estimator e : o.estimators) {
        SweepRun r;
        r.estimator = e;
        r.spp = base.march.spp;
        if (isTracking(e)) {
            for (int spp : o.spp) r.spp = spp, run(base, r);
            continue;
        }
        const size_t count = e == Estimator::March ? o.steps.size() : o.stepDepths.size();
        for (size_t k = 0; k < count; ++k)
            for (Attenuation a : o.attenuations)
                for (bool jitter : o.jitter) {
                    if (e == Estimator::March)
                        r.steps = o.steps[k];
                    else
                        r.stepDepth = o.stepDepths[k];
                    r.attenuation = a;
                    r.jitter = jitter;
                    run(base, r);
                }
    }
    for (SweepRun& r : runs) {
        r.pareto = true;
        for (const SweepRun& q : runs)
            if (&q != &r && q.seconds <= r.seconds && q.rmse <= r.rmse &&
                (q.seconds < r.seconds || q.rmse < r.rmse))
                r.pareto = false;
    }

    std::ostringstream csv, md;
    csv << "estimator,steps,shadow_steps,step_depth,spp,attenuation,jitter,seconds,density_samples,"
           "rmse,max_error,psnr_db,pareto\n";
    md << "Reference: " << refSteps << " steps, " << refJob.march.shadowSteps
       << " shadow steps, pow (double precision), midpoints; " << base.width << "x" << base.height
       << ", CPU.\n\n| run | samples | seconds | RMSE | max error | PSNR dB | Pareto |\n"
          "| --- | --- | --- | --- | --- | --- | --- |\n";
    char buf[256];
    for (const SweepRun& r : runs) {
        const bool tracking = isTracking(r.estimator);
        csv << estimatorName(r.estimator) << ',' << r.steps << ','
            << (r.estimator == Estimator::March ? shadowFor(r.steps) : 0) << ',' << r.stepDepth
            << ',' << r.spp << ',' << (tracking ? "none" : attenuationName(r.attenuation)) << ','
            << (r.jitter ? 1 : 0) << ',' << r.seconds << ',' << r.samples << ',' << r.rmse << ','
            << r.maxError << ',' << r.psnr << ',' << (r.pareto ? 1 : 0) << '\n';
        std::snprintf(buf, sizeof buf, "| %s | %.3g | %.3f | %.3g | %.3g | %.1f | %s |\n",
                      label(r).c_str(), double(r.samples), r.seconds, r.rmse, r.maxError, r.psnr,
                      r.pareto ? "yes" : "");
        md << buf;
    }
    outputs.write(csvFile, [&](const std::string& file) { writeTextFile(file, csv.str()); });
    outputs.write(mdFile, [&](const std::string& file) { writeTextFile(file, md.str()); });
    outputs.write(
        svgFile, [&](const std::string& file) { writeTextFile(file, chartSvg(sweepChart(runs))); });
    outputs.publish();
    return runs;
}

}  // namespace vdbm
