#include "cli/sweep.h"

#include "cli/chart.h"
#include "cli/image_io.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

namespace vdbm {

std::vector<SweepRun> runSweep(const Scene& scene, const SweepOptions& o)
{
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
    refJob.march.jitter = false;
    validateJob(refJob);
    if (!o.quiet)
        std::fprintf(stderr, "vdbmarch: sweep: reference (%d steps, %d shadow steps, pow)\n",
                     refSteps, refJob.march.shadowSteps);
    Image ref;
    renderCpu(scene.density, refJob, ref, {}, o.threads);

    std::vector<SweepRun> runs;
    for (int steps : o.steps)
        for (Attenuation a : o.attenuations)
            for (bool jitter : o.jitter) {
                RenderJob job = base;
                job.march.steps = steps;
                job.march.shadowSteps = shadowFor(steps);
                job.march.attenuation = a;
                job.march.jitter = jitter;
                Image img;
                const RenderStats st = renderCpu(scene.density, job, img, {}, o.threads);
                SweepRun r;
                r.steps = steps;
                r.attenuation = a;
                r.jitter = jitter;
                r.seconds = st.seconds;
                r.samples = st.densitySamples;
                const ImageDifference d = compareImages(ref, img);
                r.rmse = d.rmse;
                r.maxError = d.maxError;
                r.psnr = d.psnr;
                runs.push_back(r);
                if (!o.quiet)
                    std::fprintf(stderr, "vdbmarch: sweep: %4d steps %-13s %-8s %8.3f s  RMSE %.3g\n",
                                 steps, attenuationName(a), jitter ? "jitter" : "midpoint",
                                 r.seconds, r.rmse);
            }
    for (SweepRun& r : runs) {
        r.pareto = true;
        for (const SweepRun& q : runs)
            if (&q != &r && q.seconds <= r.seconds && q.rmse <= r.rmse &&
                (q.seconds < r.seconds || q.rmse < r.rmse))
                r.pareto = false;
    }

    std::filesystem::create_directories(o.outDir);
    std::ostringstream csv, md;
    csv << "steps,shadow_steps,attenuation,jitter,seconds,density_samples,rmse,max_error,psnr_db,"
           "pareto\n";
    md << "Reference: " << refSteps << " steps, " << refJob.march.shadowSteps
       << " shadow steps, pow (double precision), midpoints; " << base.width << "x" << base.height
       << ", CPU.\n\n| steps | attenuation | samples | seconds | RMSE | max error | PSNR dB | "
          "Pareto |\n| --- | --- | --- | --- | --- | --- | --- | --- |\n";
    char buf[256];
    for (const SweepRun& r : runs) {
        csv << r.steps << ',' << shadowFor(r.steps) << ',' << attenuationName(r.attenuation) << ','
            << (r.jitter ? 1 : 0) << ',' << r.seconds << ',' << r.samples << ',' << r.rmse << ','
            << r.maxError << ',' << r.psnr << ',' << (r.pareto ? 1 : 0) << '\n';
        std::snprintf(buf, sizeof buf, "| %d | %s%s | %.3g | %.3f | %.3g | %.3g | %.1f | %s |\n",
                      r.steps, attenuationName(r.attenuation), r.jitter ? " + jitter" : "",
                      double(r.samples), r.seconds, r.rmse, r.maxError, r.psnr,
                      r.pareto ? "yes" : "");
        md << buf;
    }
    writeTextFile(o.outDir + "/sweep.csv", csv.str());
    writeTextFile(o.outDir + "/sweep.md", md.str());
    {
        Chart chart;
        chart.title = "SWEEP: ERROR VS TIME";
        chart.xLabel = "SECONDS PER FRAME (CPU)";
        chart.yLabel = "RMSE AGAINST THE REFERENCE";
        for (Attenuation a : o.attenuations)
            for (bool jitter : o.jitter) {
                ChartSeries s;
                s.name = std::string(attenuationName(a)) + (jitter ? " jit" : "");
                s.color = jitter ? chartColor(int(a)) * 0.55f : chartColor(int(a));
                s.connect = true;
                for (const SweepRun& r : runs)
                    if (r.attenuation == a && r.jitter == jitter)
                        s.points.push_back({r.seconds, std::max(r.rmse, 1e-12)});
                chart.series.push_back(s);
            }
        ChartSeries front;
        front.name = "pareto front";
        front.color = Vec3(0.0f);
        front.connect = true;
        std::vector<SweepRun> p;
        for (const SweepRun& r : runs)
            if (r.pareto) p.push_back(r);
        std::sort(p.begin(), p.end(), [](const SweepRun& a, const SweepRun& b) { return a.seconds < b.seconds; });
        for (const SweepRun& r : p) front.points.push_back({r.seconds, std::max(r.rmse, 1e-12)});
        chart.series.push_back(front);
        writePng(o.outDir + "/sweep.png", drawChart(chart), 0.0f);
    }
    return runs;
}

}  // namespace vdbm
