// The results' charts: the sweep's, the attenuation benchmark's and the transport table's, each
// from its rows, and from the CSV a run wrote (`vdbmarch chart FILE.csv`): one chart code for
// every table the project measures.
#pragma once

#include "cli/chart.h"
#include "cli/sweep.h"
#include "march/attenuation_bench.h"

#include <string>
#include <vector>

namespace vdbm {

/// RMSE against seconds: a series per estimator, attenuation and jitter (tracking estimators:
/// per estimator), in the order the runs first show them, over the Pareto front.
Chart sweepChart(const std::vector<SweepRun>& runs);

/// Relative error of T against ns per step (T read every step), a series per backend and
/// variant.
Chart attenuationChart(const std::vector<AttenuationResult>& results);

/// One row of the transport table (vdbmarch_bench --transport).
struct TransportPoint {
    std::string field, transport, setting;
    double ms = 0.0, rmse = 0.0;
};

/// RMSE against ms, per field: a series per transport (paths: per bounce limit) over the
/// field's Pareto front. `where` (the machine and resolution), if any, goes into the title.
Chart transportChart(const std::vector<TransportPoint>& points, const std::string& where);

/// One row of the load benchmark (bench/load_bench.sh, LOAD_CSV): a run on a grid of
/// `voxels` active voxels; `loadSeconds` < 0 where the run reports none (vdb_render).
struct LoadPoint {
    double voxels = 0.0;
    std::string run;
    double wallSeconds = 0.0, loadSeconds = -1.0, peakMib = 0.0;
};

/// Seconds against active voxels: each run's whole-run time and, where it has one, its load
/// time, a series each, connected in order of size.
Chart loadChart(const std::vector<LoadPoint>& points);

/// The rows of a CSV the sweep, the attenuation benchmark or the transport table wrote. Each
/// throws std::runtime_error naming the file and the line it cannot read.
std::vector<SweepRun> readSweepCsv(const std::string& path);
std::vector<AttenuationResult> readAttenuationCsv(const std::string& path);
std::vector<TransportPoint> readTransportCsv(const std::string& path);
std::vector<LoadPoint> readLoadCsv(const std::string& path);

/// The chart of any of those CSVs (or the load benchmark's), told apart by their headers, as SVG;
/// `title` replaces the chart's own where given.
std::string chartOfCsv(const std::string& path, const std::string& title = "");

}  // namespace vdbm
