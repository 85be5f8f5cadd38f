#include "cli/chart.h"

#include "cli/image_io.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

namespace vdbm {

namespace {

std::string escapeXml(const std::string& s)
{
    std::string out;
    for (char c : s) {
        switch (c) {
            case '&':
                out += "&amp;";
                break;
            case '<':
                out += "&lt;";
                break;
            case '>':
                out += "&gt;";
                break;
            case '"':
                out += "&quot;";
                break;
            default:
                out += c;
        }
    }
    return out;
}

std::string hexColor(Vec3 linear)
{
    char b[8];
    std::snprintf(b, sizeof b, "#%02x%02x%02x", srgb8(linear.x), srgb8(linear.y), srgb8(linear.z));
    return b;
}

/// 10 to the power e, as 10 with a superscript exponent (plain numbers from 0.01 to 1000).
std::string decadeLabel(int e)
{
    if (e >= -2 && e <= 3) {
        char b[16];
        std::snprintf(b, sizeof b, "%g", std::pow(10.0, e));
        return b;
    }
    static const char* const kDigits[] = {"⁰", "¹", "²", "³", "⁴", "⁵", "⁶", "⁷", "⁸", "⁹"};
    std::string s = "10";
    if (e < 0) s += "⁻";
    for (char c : std::to_string(std::abs(e))) s += kDigits[c - '0'];
    return s;
}

/// One axis: data range to pixels, and where its ticks go.
struct Axis {
    bool log;
    double lo, hi;  // in axis units: log10 of the value on a log axis
    double step;    // linear: the tick spacing

    static Axis fit(bool log, double lo, double hi)
    {
        if (lo > hi) lo = 0.0, hi = 1.0;
        if (log) {
            lo = std::floor(lo), hi = std::ceil(hi);
            if (hi - lo < 1.0) hi = lo + 1.0;
            return {true, lo, hi, 1.0};
        }
        if (hi - lo < 1e-12) lo -= 0.5, hi += 0.5;
        // A step of 1, 2 or 5 times a power of ten, for about five intervals.
        const double raw = (hi - lo) / 5.0, p = std::pow(10.0, std::floor(std::log10(raw)));
        const double step = raw / p < 1.5   ? p
                            : raw / p < 3.5 ? 2 * p
                            : raw / p < 7.5 ? 5 * p
                                            : 10 * p;
        return {false, std::floor(lo / step) * step, std::ceil(hi / step) * step, step};
    }
    double map(double v) const { return log ? std::log10(v) : v; }
    double frac(double a) const { return (a - lo) / (hi - lo); }
    /// Major ticks (labelled) and minor ticks (2..9 of each decade), in axis units.
    void ticks(std::vector<std::pair<double, std::string>>& major, std::vector<double>& minor) const
    {
        if (log) {
            for (int e = int(lo); e <= int(hi); ++e) {
                major.push_back({double(e), decadeLabel(e)});
                if (e < int(hi))
                    for (int m = 2; m <= 9; ++m) minor.push_back(e + std::log10(double(m)));
            }
            return;
        }
        for (double v = lo; v <= hi + step * 1e-6; v += step) {
            char b[32];
            std::snprintf(b, sizeof b, "%g", std::fabs(v) < step * 1e-6 ? 0.0 : v);
            major.push_back({v, b});
        }
    }
};

}  // namespace

Vec3 chartColor(int i)
{
    // Tableau 10's first eight, linear RGB.
    static const Vec3 kColors[8] = {{0.051f, 0.216f, 0.456f}, {1.0f, 0.231f, 0.0f},
                                    {0.073f, 0.418f, 0.047f}, {0.708f, 0.012f, 0.025f},
                                    {0.305f, 0.195f, 0.474f}, {0.238f, 0.102f, 0.07f},
                                    {0.784f, 0.246f, 0.548f}, {0.216f, 0.216f, 0.216f}};
    return kColors[((i % 8) + 8) % 8];
}

std::string chartSvg(const Chart& chart, int width, int height)
{
    const auto usable = [&](double x, double y) {
        return std::isfinite(x) && std::isfinite(y) && (!chart.logX || x > 0) &&
               (!chart.logY || y > 0);
    };
    double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
    Axis ax{chart.logX, 0, 1, 1}, ay{chart.logY, 0, 1, 1};
    for (const ChartSeries& s : chart.series)
        for (const auto& [x, y] : s.points)
            if (usable(x, y)) {
                x0 = std::min(x0, ax.map(x)), x1 = std::max(x1, ax.map(x));
                y0 = std::min(y0, ay.map(y)), y1 = std::max(y1, ay.map(y));
            }
    ax = Axis::fit(chart.logX, x0, x1);
    ay = Axis::fit(chart.logY, y0, y1);
    // The legend takes what its longest name needs (about 7.5 px a character at 13 px).
    size_t longest = 0;
    for (const ChartSeries& s : chart.series) longest = std::max(longest, s.name.size());
    const double left = 80, right = width - (longest ? 60.0 + 7.5 * double(longest) : 30.0);
    const double top = 50, bottom = height - 60;
    const auto px = [&](double a) { return left + ax.frac(a) * (right - left); };
    const auto py = [&](double a) { return bottom - ay.frac(a) * (bottom - top); };

    std::ostringstream o;
    o.precision(6);
    o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << width << "\" height=\"" << height
      << "\" viewBox=\"0 0 " << width << ' ' << height
      << "\" font-family=\"Helvetica, Arial, sans-serif\" font-size=\"13\">\n"
      << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
      << "<text x=\"" << left << "\" y=\"30\" font-size=\"18\" font-weight=\"bold\">"
      << escapeXml(chart.title) << "</text>\n";
    std::vector<std::pair<double, std::string>> xMajor, yMajor;
    std::vector<double> xMinor, yMinor;
    ax.ticks(xMajor, xMinor);
    ay.ticks(yMajor, yMinor);
    o << "<g stroke=\"#eeeeee\">\n";
    for (double a : xMinor)
        o << "<line x1=\"" << px(a) << "\" y1=\"" << top << "\" x2=\"" << px(a) << "\" y2=\""
          << bottom << "\"/>\n";
    for (double a : yMinor)
        o << "<line x1=\"" << left << "\" y1=\"" << py(a) << "\" x2=\"" << right << "\" y2=\""
          << py(a) << "\"/>\n";
    o << "</g>\n<g stroke=\"#c8c8c8\">\n";
    for (const auto& t : xMajor)
        o << "<line x1=\"" << px(t.first) << "\" y1=\"" << top << "\" x2=\"" << px(t.first)
          << "\" y2=\"" << bottom << "\"/>\n";
    for (const auto& t : yMajor)
        o << "<line x1=\"" << left << "\" y1=\"" << py(t.first) << "\" x2=\"" << right << "\" y2=\""
          << py(t.first) << "\"/>\n";
    o << "</g>\n<g text-anchor=\"middle\">\n";
    for (const auto& t : xMajor)
        o << "<text x=\"" << px(t.first) << "\" y=\"" << bottom + 18 << "\">" << t.second
          << "</text>\n";
    o << "</g>\n<g text-anchor=\"end\">\n";
    for (const auto& t : yMajor)
        o << "<text x=\"" << left - 8 << "\" y=\"" << py(t.first) + 4 << "\">" << t.second
          << "</text>\n";
    o << "</g>\n"
      << "<rect x=\"" << left << "\" y=\"" << top << "\" width=\"" << right - left << "\" height=\""
      << bottom - top << "\" fill=\"none\" stroke=\"black\"/>\n"
      << "<text x=\"" << (left + right) / 2 << "\" y=\"" << height - 20
      << "\" text-anchor=\"middle\">" << escapeXml(chart.xLabel) << "</text>\n"
      << "<text transform=\"translate(20," << (top + bottom) / 2
      << ") rotate(-90)\" text-anchor=\"middle\">" << escapeXml(chart.yLabel) << "</text>\n";

    // Highlighted series first, so that the others are drawn over their band.
    std::vector<const ChartSeries*> order;
    for (const ChartSeries& s : chart.series)
        if (s.highlight) order.push_back(&s);
    for (const ChartSeries& s : chart.series)
        if (!s.highlight) order.push_back(&s);
    for (const ChartSeries* s : order) {
        const std::string c = hexColor(s->color);
        o << "<g class=\"series\" data-name=\"" << escapeXml(s->name) << "\">\n";
        std::vector<std::pair<double, double>> at;
        for (const auto& [x, y] : s->points)
            if (usable(x, y)) at.push_back({px(ax.map(x)), py(ay.map(y))});
        if ((s->connect || s->highlight) && at.size() > 1) {
            o << "<polyline fill=\"none\" stroke=\"" << c << "\""
              << (s->highlight ? " stroke-width=\"9\" stroke-opacity=\"0.25\" "
                                 "stroke-linecap=\"round\" stroke-linejoin=\"round\""
                               : " stroke-width=\"1.5\"")
              << " points=\"";
            for (const auto& p : at) o << p.first << ',' << p.second << ' ';
            o << "\"/>\n";
        }
        if (!s->highlight)
            for (const auto& p : at)
                o << "<circle cx=\"" << p.first << "\" cy=\"" << p.second << "\" r=\"3.5\" fill=\""
                  << c << "\"/>\n";
        o << "</g>\n";
    }
    // The legend, in the chart's order.
    double ly = top + 8;
    for (const ChartSeries& s : chart.series) {
        const std::string c = hexColor(s.color);
        if (s.highlight)
            o << "<line x1=\"" << right + 16 << "\" y1=\"" << ly << "\" x2=\"" << right + 40
              << "\" y2=\"" << ly << "\" stroke=\"" << c
              << "\" stroke-width=\"9\" stroke-opacity=\"0.25\"/>\n";
        else
            o << "<circle cx=\"" << right + 28 << "\" cy=\"" << ly << "\" r=\"4\" fill=\"" << c
              << "\"/>\n";
        o << "<text x=\"" << right + 48 << "\" y=\"" << ly + 4 << "\">" << escapeXml(s.name)
          << "</text>\n";
        ly += 20;
    }
    o << "</svg>\n";
    return o.str();
}

}  // namespace vdbm
