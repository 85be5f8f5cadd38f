// Scatter charts as SVG: log or linear axes with tick labels, a grid, coloured series and a
// legend; a highlighted series (a Pareto front) is drawn under the others. Real text, so a
// browser or a code host shows the chart as the CSV beside it says.
#pragma once

#include "core/math.h"

#include <string>
#include <utility>
#include <vector>

namespace vdbm {

struct ChartSeries {
    std::string name;
    Vec3 color;  ///< linear RGB
    std::vector<std::pair<double, double>> points;
    bool connect = false;    ///< draw lines between consecutive points
    bool highlight = false;  ///< a broad band under the points (the Pareto front)
};

struct Chart {
    std::string title, xLabel, yLabel;
    bool logX = true, logY = true;
    std::vector<ChartSeries> series;
};

/// The colour of series i of a family of up to eight, linear RGB.
Vec3 chartColor(int i);

/// The chart as an SVG document of width x height; points that are not finite (or <= 0 on a
/// log axis) are left out.
std::string chartSvg(const Chart& chart, int width = 960, int height = 600);

}  // namespace vdbm
