// Minimal scatter charts (log axes, coloured series, a legend, a 3x5 pixel font) drawn into an
// Image, for the PNGs the benchmarks write. No plotting library is needed.
#pragma once

#include "march/render.h"

#include <string>
#include <vector>

namespace vdbm {

struct ChartSeries {
    std::string name;
    Vec3 color;  ///< linear RGB
    std::vector<std::pair<double, double>> points;
    bool connect = false;  ///< draw lines between consecutive points
};

struct Chart {
    std::string title, xLabel, yLabel;
    bool logX = true, logY = true;
    std::vector<ChartSeries> series;
};

/// The colour of series i of a family of up to four (one per attenuation variant), linear RGB.
Vec3 chartColor(int i);

/// Renders the chart at width x height; points that are not finite (or <= 0 on a log axis) are
/// left out.
Image drawChart(const Chart& chart, int width = 960, int height = 600);

}  // namespace vdbm
