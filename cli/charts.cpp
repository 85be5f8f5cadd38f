#include "cli/charts.h"

#include <algorithm>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>

namespace vdbm {

Chart sweepChart(const std::vector<SweepRun>& runs)
{
    Chart chart;
    chart.title = "Sweep: error against time";
    chart.xLabel = "seconds per frame";
    chart.yLabel = "RMSE against the reference";
    ChartSeries front;
    front.name = "Pareto front";
    front.color = Vec3(0.0f);
    front.highlight = true;
    std::vector<SweepRun> best;
    for (const SweepRun& r : runs)
        if (r.pareto) best.push_back(r);
    std::sort(best.begin(), best.end(),
              [](const SweepRun& a, const SweepRun& b) { return a.seconds < b.seconds; });
    for (const SweepRun& r : best) front.points.push_back({r.seconds, std::max(r.rmse, 1e-12)});
    chart.series.push_back(front);
    const bool estimators = std::any_of(runs.begin(), runs.end(), [&](const SweepRun& r) {
        return r.estimator != runs.front().estimator;
    });
    // A series per estimator, attenuation and jitter; a jittered series takes its unjittered
    // one's colour, darker.
    std::vector<std::string> bases;
    for (const SweepRun& r : runs) {
        const bool tracking = isTracking(r.estimator);
        const bool named = estimators || r.estimator != Estimator::March;
        const std::string base =
            tracking ? std::string(estimatorName(r.estimator))
                     : (named ? std::string(estimatorName(r.estimator)) + " " : "") +
                           attenuationName(r.attenuation);
        const std::string name = base + (r.jitter && !tracking ? " jittered" : "");
        auto it = std::find_if(chart.series.begin(), chart.series.end(),
                               [&](const ChartSeries& s) { return s.name == name; });
        if (it == chart.series.end()) {
            auto b = std::find(bases.begin(), bases.end(), base);
            if (b == bases.end()) b = bases.insert(bases.end(), base);
            ChartSeries s;
            s.name = name;
            s.color = chartColor(int(b - bases.begin())) * (name != base ? 0.45f : 1.0f);
            s.connect = true;
            it = chart.series.insert(chart.series.end(), s);
        }
        it->points.push_back({r.seconds, std::max(r.rmse, 1e-12)});
    }
    return chart;
}

Chart attenuationChart(const std::vector<AttenuationResult>& results)
{
    Chart chart;
    chart.title = "Attenuation: error against cost";
    chart.xLabel = "ns per step (T read every step)";
    chart.yLabel = "relative error of T";
    for (const std::string backend : {"cpu", "cuda"})
        for (int v = 0; v < 4; ++v) {
            ChartSeries s;
            s.name = backend + " " + attenuationName(Attenuation(v));
            s.color = chartColor(backend == "cpu" ? v : v + 4);
            for (const AttenuationResult& r : results)
                if (r.backend == backend && int(r.variant) == v && r.exact >= 1.17549435e-38)
                    s.points.push_back({r.nsReadEveryStep, std::max(r.relError, 1e-10)});
            if (!s.points.empty()) chart.series.push_back(s);
        }
    return chart;
}

Chart transportChart(const std::vector<TransportPoint>& points, const std::string& where)
{
    Chart chart;
    chart.title = "Transport: error against time" + (where.empty() ? "" : " (" + where + ")");
    chart.xLabel = "ms per frame";
    chart.yLabel = "RMSE against the converged path tracer";
    std::vector<std::string> fields;
    for (const TransportPoint& p : points)
        if (std::find(fields.begin(), fields.end(), p.field) == fields.end())
            fields.push_back(p.field);
    // A series per transport, and for paths per bounce limit ("16 bounces, 4 spp").
    const auto seriesName = [](const TransportPoint& p) {
        const size_t b = p.setting.find(" bounces");
        return p.field + ", " + p.transport +
               (b == std::string::npos ? "" : ", " + p.setting.substr(0, b) + " bounces");
    };
    int colour = 0;
    for (const std::string& field : fields) {
        std::vector<TransportPoint> mine;
        for (const TransportPoint& p : points)
            if (p.field == field) mine.push_back(p);
        std::sort(mine.begin(), mine.end(),
                  [](const TransportPoint& a, const TransportPoint& b) { return a.ms < b.ms; });
        ChartSeries front;
        front.name = field + ": Pareto front";
        front.color = chartColor(colour);
        front.highlight = true;
        double best = 1e300;
        for (const TransportPoint& p : mine)
            if (p.rmse < best) best = p.rmse, front.points.push_back({p.ms, p.rmse});
        chart.series.push_back(front);
        std::vector<ChartSeries> series;
        for (const TransportPoint& p : points) {
            if (p.field != field) continue;
            const std::string name = seriesName(p);
            auto it = std::find_if(series.begin(), series.end(),
                                   [&](const ChartSeries& s) { return s.name == name; });
            if (it == series.end()) {
                ChartSeries s;
                s.name = name;
                s.color = chartColor(colour++);
                s.connect = true;
                it = series.insert(series.end(), s);
            }
            it->points.push_back({p.ms, p.rmse});
        }
        chart.series.insert(chart.series.end(), series.begin(), series.end());
    }
    return chart;
}

namespace {

/// A CSV's header and rows, each row's cells by the header's names.
struct Csv {
    std::vector<std::string> header;
    std::vector<std::vector<std::string>> rows;
};

std::vector<std::string> split(const std::string& line)
{
    std::vector<std::string> cells;
    std::stringstream in(line);
    for (std::string cell; std::getline(in, cell, ',');) cells.push_back(cell);
    if (!line.empty() && line.back() == ',') cells.push_back("");
    return cells;
}

Csv readCsv(const std::string& path)
{
    std::ifstream in(path);
    if (!in) throw std::runtime_error(path + ": cannot open the file");
    Csv csv;
    std::string line;
    if (!std::getline(in, line)) throw std::runtime_error(path + ": empty");
    csv.header = split(line);
    while (std::getline(in, line))
        if (!line.empty()) csv.rows.push_back(split(line));
    return csv;
}

/// Reads row r's cells by column name; a number that does not parse names the line.
class Row {
public:
    Row(const Csv& csv, size_t r, const std::string& path) : mCsv(csv), mRow(r), mPath(path) {}
    bool has(const std::string& column) const { return index(column) >= 0; }
    std::string text(const std::string& column) const
    {
        const int i = index(column);
        if (i < 0) fail("has no column '" + column + "'");
        if (size_t(i) >= mCsv.rows[mRow].size()) fail("is short of cells");
        return mCsv.rows[mRow][size_t(i)];
    }
    double number(const std::string& column) const
    {
        const std::string t = text(column);
        char* end = nullptr;
        const double v = std::strtod(t.c_str(), &end);
        if (t.empty() || *end) fail("column " + column + ": '" + t + "' is not a number");
        return v;
    }
    [[noreturn]] void fail(const std::string& what) const
    {
        throw std::runtime_error(mPath + ": line " + std::to_string(mRow + 2) + " " + what);
    }

private:
    int index(const std::string& column) const
    {
        const auto it = std::find(mCsv.header.begin(), mCsv.header.end(), column);
        return it == mCsv.header.end() ? -1 : int(it - mCsv.header.begin());
    }
    const Csv& mCsv;
    size_t mRow;
    const std::string& mPath;
};

bool headerStarts(const Csv& csv, std::initializer_list<const char*> names)
{
    size_t i = 0;
    for (const char* n : names)
        if (i >= csv.header.size() || csv.header[i++] != n) return false;
    return true;
}

bool isSweep(const Csv& csv)
{
    for (const char* n : {"attenuation", "jitter", "seconds", "rmse", "pareto"})
        if (std::find(csv.header.begin(), csv.header.end(), n) == csv.header.end()) return false;
    return true;
}

}  // namespace

std::vector<SweepRun> readSweepCsv(const std::string& path)
{
    const Csv csv = readCsv(path);
    if (!isSweep(csv)) throw std::runtime_error(path + ": not a sweep's CSV (unexpected header)");
    std::vector<SweepRun> runs;
    for (size_t i = 0; i < csv.rows.size(); ++i) {
        const Row row(csv, i, path);
        SweepRun r;
        if (row.has("estimator") && !valueIn(kEstimatorNames, row.text("estimator"), r.estimator))
            row.fail("names no estimator: '" + row.text("estimator") + "'");
        // Tracking estimators do no attenuation arithmetic: "none".
        if (!isTracking(r.estimator) &&
            !valueIn(kAttenuationNames, row.text("attenuation"), r.attenuation))
            row.fail("names no attenuation: '" + row.text("attenuation") + "'");
        r.steps = int(row.number("steps"));
        if (row.has("step_depth")) r.stepDepth = float(row.number("step_depth"));
        if (row.has("spp")) r.spp = int(row.number("spp"));
        r.jitter = row.number("jitter") != 0.0;
        r.seconds = row.number("seconds");
        r.rmse = row.number("rmse");
        r.pareto = row.number("pareto") != 0.0;
        runs.push_back(r);
    }
    return runs;
}

std::vector<AttenuationResult> readAttenuationCsv(const std::string& path)
{
    const Csv csv = readCsv(path);
    if (!headerStarts(csv, {"backend", "variant", "steps", "tau"}))
        throw std::runtime_error(path + ": not an attenuation.csv (unexpected header)");
    std::vector<AttenuationResult> out;
    for (size_t i = 0; i < csv.rows.size(); ++i) {
        const Row row(csv, i, path);
        AttenuationResult r;
        r.backend = row.text("backend");
        if (!valueIn(kAttenuationNames, row.text("variant"), r.variant))
            row.fail("names no attenuation: '" + row.text("variant") + "'");
        r.steps = int(row.number("steps"));
        r.tau = row.number("tau");
        r.nsAccumulate = row.number("ns_per_step_accumulate");
        r.nsReadEveryStep = row.number("ns_per_step_read_every_step");
        r.t = row.number("t");
        r.exact = row.number("exact");
        r.relError = row.number("rel_error");
        out.push_back(r);
    }
    return out;
}

std::vector<TransportPoint> readTransportCsv(const std::string& path)
{
    const Csv csv = readCsv(path);
    if (!headerStarts(csv, {"field", "transport", "setting", "ms", "density_samples", "rmse"}))
        throw std::runtime_error(path + ": not a transport table's CSV (unexpected header)");
    std::vector<TransportPoint> points;
    for (size_t i = 0; i < csv.rows.size(); ++i) {
        // The setting may hold commas ("2 octaves, 256 steps"): the four numbers end the row.
        const std::vector<std::string>& c = csv.rows[i];
        if (c.size() < 7)
            throw std::runtime_error(path + ": line " + std::to_string(i + 2) +
                                     " is short of cells");
        TransportPoint p;
        p.field = c[0];
        p.transport = c[1];
        p.setting = c[2];
        for (size_t k = 3; k + 4 < c.size(); ++k) p.setting += "," + c[k];
        char* end = nullptr;
        p.ms = std::strtod(c[c.size() - 4].c_str(), &end);
        const bool msOk = *end == 0;
        p.rmse = std::strtod(c[c.size() - 2].c_str(), &end);
        if (!msOk || *end || c[c.size() - 4].empty())
            throw std::runtime_error(path + ": line " + std::to_string(i + 2) + " is malformed");
        points.push_back(p);
    }
    return points;
}

Chart loadChart(const std::vector<LoadPoint>& points)
{
    Chart chart;
    chart.title = "Load: time against grid size";
    chart.xLabel = "active voxels";
    chart.yLabel = "seconds";
    std::vector<std::string> runs;
    for (const LoadPoint& p : points)
        if (std::find(runs.begin(), runs.end(), p.run) == runs.end()) runs.push_back(p.run);
    int colour = 0;
    for (const std::string& run : runs) {
        ChartSeries wall, load;
        wall.name = run + ", whole run";
        load.name = run + ", load";
        wall.color = load.color = chartColor(colour++);
        load.color = load.color * 0.6f;
        wall.connect = load.connect = true;
        for (const LoadPoint& p : points) {
            if (p.run != run) continue;
            wall.points.push_back({p.voxels, p.wallSeconds});
            if (p.loadSeconds >= 0.0) load.points.push_back({p.voxels, p.loadSeconds});
        }
        for (ChartSeries* s : {&wall, &load}) {
            std::sort(s->points.begin(), s->points.end());
            if (!s->points.empty()) chart.series.push_back(*s);
        }
    }
    return chart;
}

std::vector<LoadPoint> readLoadCsv(const std::string& path)
{
    const Csv csv = readCsv(path);
    if (!headerStarts(csv, {"active_voxels", "run", "wall_seconds", "load_seconds", "peak_mib"}))
        throw std::runtime_error(path + ": not a load benchmark's CSV (unexpected header)");
    std::vector<LoadPoint> points;
    for (size_t i = 0; i < csv.rows.size(); ++i) {
        const Row row(csv, i, path);
        const size_t cells = csv.rows[i].size();
        if (cells != 5) row.fail("has " + std::to_string(cells) + " cells, not 5");
        LoadPoint p;
        p.voxels = row.number("active_voxels");
        p.run = row.text("run");
        p.wallSeconds = row.number("wall_seconds");
        // vdb_render reports no load time: the cell is empty.
        p.loadSeconds = row.text("load_seconds").empty() ? -1.0 : row.number("load_seconds");
        p.peakMib = row.number("peak_mib");
        points.push_back(p);
    }
    return points;
}

std::string chartOfCsv(const std::string& path, const std::string& title)
{
    const Csv csv = readCsv(path);
    Chart chart;
    if (headerStarts(csv, {"field", "transport", "setting"}))
        chart = transportChart(readTransportCsv(path), "");
    else if (headerStarts(csv, {"backend", "variant", "steps", "tau"}))
        chart = attenuationChart(readAttenuationCsv(path));
    else if (headerStarts(csv, {"active_voxels", "run"}))
        chart = loadChart(readLoadCsv(path));
    else if (isSweep(csv))
        chart = sweepChart(readSweepCsv(path));
    else
        throw std::runtime_error(path +
                                 ": not a CSV vdbmarch charts (a sweep's, attenuation.csv, "
                                 "transport.csv or load.csv)");
    if (!title.empty()) chart.title = title;
    return chartSvg(chart);
}

}  // namespace vdbm
