// The SVG charts: tick labels, points left out, escaping, the highlighted series' place; the
// results' CSVs charted from their headers.
#include "cli/charts.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <string>

using namespace vdbm;

namespace {

size_t count(const std::string& s, const std::string& what)
{
    size_t n = 0;
    for (size_t at = s.find(what); at != std::string::npos; at = s.find(what, at + what.size()))
        ++n;
    return n;
}

/// The text of the series group named `name`.
std::string group(const std::string& svg, const std::string& name)
{
    const size_t at = svg.find("<g class=\"series\" data-name=\"" + name + "\">");
    if (at == std::string::npos) return "";
    return svg.substr(at, svg.find("</g>", at) - at);
}

}  // namespace

TEST(Chart, LogAxesAreLabelledByDecades)
{
    Chart c;
    c.title = "t";
    ChartSeries s;
    s.name = "runs";
    s.points = {{0.05, 3e-5}, {40.0, 2e-2}};
    c.series.push_back(s);
    const std::string svg = chartSvg(c);
    // x from 0.01 to 100 in plain numbers; y from 1e-5 to 0.1, below 0.01 as powers of ten.
    for (const char* label :
         {">0.01<", ">0.1<", ">1<", ">10<", ">100<", ">10⁻⁵<", ">10⁻⁴<", ">10⁻³<"})
        EXPECT_NE(svg.find(label), std::string::npos) << label;
    EXPECT_EQ(svg.find(">1000<"), std::string::npos)
        << "the axis ends at the decade above the data";
    EXPECT_EQ(svg.find("1E"), std::string::npos);
    EXPECT_EQ(svg.rfind("<svg ", 0), 0u);
    EXPECT_NE(svg.find("</svg>"), std::string::npos);
    EXPECT_EQ(count(svg, "<g"), count(svg, "</g>"));
}

TEST(Chart, LinearAxesTakeRoundSteps)
{
    Chart c;
    c.logX = c.logY = false;
    ChartSeries s;
    s.name = "a";
    s.points = {{0.0, 0.3}, {9.0, 1.7}};
    c.series.push_back(s);
    const std::string svg = chartSvg(c);
    for (const char* label : {">0<", ">2<", ">4<", ">6<", ">8<", ">10<", ">0.2<", ">1.8<"})
        EXPECT_NE(svg.find(label), std::string::npos) << label;
}

TEST(Chart, PointsALogAxisCannotShowAreLeftOut)
{
    Chart c;
    ChartSeries s;
    s.name = "mixed";
    const double nan = std::numeric_limits<double>::quiet_NaN();
    s.points = {{1.0, 1.0}, {-1.0, 1.0}, {2.0, 0.0}, {nan, 1.0}, {3.0, INFINITY}, {4.0, 2.0}};
    c.series.push_back(s);
    const std::string g = group(chartSvg(c), "mixed");
    ASSERT_FALSE(g.empty());
    EXPECT_EQ(count(g, "<circle"), 2u);
    EXPECT_EQ(g.find("nan"), std::string::npos);
    EXPECT_EQ(g.find("inf"), std::string::npos);
    // On linear axes, negative and zero values stand.
    c.logX = c.logY = false;
    EXPECT_EQ(count(group(chartSvg(c), "mixed"), "<circle"), 4u);
}

TEST(Chart, TextIsEscapedAndTheFrontIsDrawnFirst)
{
    Chart c;
    c.title = "a < b & \"c\"";
    ChartSeries runs, front;
    runs.name = "runs";
    runs.points = {{1.0, 1.0}, {2.0, 0.5}};
    front.name = "Pareto front";
    front.highlight = true;
    front.points = {{1.0, 1.0}, {2.0, 0.5}};
    c.series = {runs, front};
    const std::string svg = chartSvg(c);
    EXPECT_NE(svg.find("a &lt; b &amp; &quot;c&quot;"), std::string::npos);
    EXPECT_EQ(svg.find("a < b"), std::string::npos);
    const size_t f = svg.find("data-name=\"Pareto front\""), r = svg.find("data-name=\"runs\"");
    ASSERT_NE(f, std::string::npos);
    ASSERT_NE(r, std::string::npos);
    EXPECT_LT(f, r) << "the front's band lies under the runs";
    const std::string band = group(svg, "Pareto front");
    EXPECT_EQ(count(band, "<circle"), 0u);
    EXPECT_NE(band.find("stroke-width=\"9\""), std::string::npos);
    // The legend keeps the chart's order: runs first.
    EXPECT_LT(svg.find(">runs</text>"), svg.find(">Pareto front</text>"));
}

namespace {

std::string writeFile(const std::string& name, const std::string& text)
{
    const std::string path = ::testing::TempDir() + "/" + name;
    std::ofstream(path) << text;
    return path;
}

}  // namespace

TEST(Chart, ResultsCsvsAreToldApartByTheirHeaders)
{
    // A sweep's CSV as the first sweeps wrote it (no estimator column).
    const std::string sweep = chartOfCsv(writeFile(
        "sweep.csv",
        "steps,shadow_steps,attenuation,jitter,seconds,density_samples,rmse,max_error,psnr_db,"
        "pareto\n"
        "8,1,incremental,0,0.05,100,0.07,0.7,22,1\n8,1,incremental,1,0.07,100,0.08,0.8,22,0\n"
        "16,2,pow,0,0.1,200,0.01,0.1,40,1\n"));
    for (const char* name : {"data-name=\"incremental\"", "data-name=\"incremental jittered\"",
                             "data-name=\"pow\"", "data-name=\"Pareto front\""})
        EXPECT_NE(sweep.find(name), std::string::npos) << name;
    EXPECT_NE(sweep.find("Sweep: error against time"), std::string::npos);
    // Transport: a setting with a comma in it.
    const std::string transport =
        chartOfCsv(writeFile("transport.csv",
                             "field,transport,setting,ms,density_samples,rmse,relative_rmse\n"
                             "grid,octaves,2 octaves, 256 steps,8.1,1e8,0.078,0.57\n"
                             "grid,path,16 bounces, 1 spp,0.9,6e5,0.22,1.6\n"
                             "grid,path,16 bounces, 4 spp,2.4,2e6,0.11,0.8\n"),
                   "my title");
    EXPECT_NE(transport.find("data-name=\"grid, octaves\""), std::string::npos);
    EXPECT_NE(transport.find("data-name=\"grid, path, 16 bounces\""), std::string::npos);
    EXPECT_NE(transport.find(">my title<"), std::string::npos);
    EXPECT_EQ(count(group(transport, "grid, path, 16 bounces"), "<circle"), 2u);
    const std::string attenuation = chartOfCsv(writeFile(
        "attenuation.csv",
        "backend,variant,steps,tau,ns_per_step_accumulate,ns_per_step_read_every_step,t,exact,"
        "rel_error\ncpu,powf,10,1e-06,9.1,27.9,0.999998927,0.999999,7.2e-08\n"));
    EXPECT_NE(attenuation.find("data-name=\"cpu powf\""), std::string::npos);
    // Load: a whole-run series per run, a load series where the run reports its load.
    const std::string load =
        chartOfCsv(writeFile("load.csv",
                             "active_voxels,run,wall_seconds,load_seconds,peak_mib\n"
                             "764380,vdb_render,0.06,,40\n764380,nvdb,0.13,0.027,90\n"
                             "23300000,vdb_render,0.25,,69\n23300000,nvdb,0.61,0.403,343\n"));
    EXPECT_EQ(count(group(load, "vdb_render, whole run"), "<circle"), 2u);
    EXPECT_EQ(load.find("data-name=\"vdb_render, load\""), std::string::npos);
    EXPECT_EQ(count(group(load, "nvdb, load"), "<circle"), 2u);
    EXPECT_NE(load.find("Load: time against grid size"), std::string::npos);
}

TEST(Chart, ABadCsvNamesItsFileAndLine)
{
    const std::string bad = writeFile(
        "bad.csv",
        "steps,shadow_steps,attenuation,jitter,seconds,density_samples,rmse,max_error,psnr_db,"
        "pareto\n8,1,incremental,0,fast,100,0.07,0.7,22,1\n");
    try {
        chartOfCsv(bad);
        ADD_FAILURE() << "no error";
    } catch (const std::runtime_error& e) {
        EXPECT_NE(
            std::string(e.what()).find(bad + ": line 2 column seconds: 'fast' is not a number"),
            std::string::npos)
            << e.what();
    }
    const std::string shortRow = writeFile(
        "short.csv", "active_voxels,run,wall_seconds,load_seconds,peak_mib\n1e6,vdb,0.1\n");
    try {
        chartOfCsv(shortRow);
        ADD_FAILURE() << "no error";
    } catch (const std::runtime_error& e) {
        EXPECT_NE(std::string(e.what()).find(shortRow + ": line 2 has 3 cells, not 5"),
                  std::string::npos)
            << e.what();
    }
    const std::string other = writeFile("other.csv", "a,b\n1,2\n");
    EXPECT_THROW(chartOfCsv(other), std::runtime_error);
    EXPECT_THROW(chartOfCsv(::testing::TempDir() + "/no-such.csv"), std::runtime_error);
}
