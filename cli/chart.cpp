#include "cli/chart.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>

namespace vdbm {

namespace {

// 3x5 glyphs, rows top to bottom, 3 bits each (4 = left column).
struct Glyph {
    char c;
    unsigned char rows[5];
};
constexpr Glyph kFont[] = {
    {'0', {7, 5, 5, 5, 7}}, {'1', {2, 6, 2, 2, 7}}, {'2', {7, 1, 7, 4, 7}}, {'3', {7, 1, 3, 1, 7}},
    {'4', {5, 5, 7, 1, 1}}, {'5', {7, 4, 7, 1, 7}}, {'6', {7, 4, 7, 5, 7}}, {'7', {7, 1, 1, 2, 2}},
    {'8', {7, 5, 7, 5, 7}}, {'9', {7, 5, 7, 1, 7}}, {'A', {2, 5, 7, 5, 5}}, {'B', {6, 5, 6, 5, 6}},
    {'C', {3, 4, 4, 4, 3}}, {'D', {6, 5, 5, 5, 6}}, {'E', {7, 4, 6, 4, 7}}, {'F', {7, 4, 6, 4, 4}},
    {'G', {3, 4, 5, 5, 3}}, {'H', {5, 5, 7, 5, 5}}, {'I', {7, 2, 2, 2, 7}}, {'J', {1, 1, 1, 5, 2}},
    {'K', {5, 5, 6, 5, 5}}, {'L', {4, 4, 4, 4, 7}}, {'M', {5, 7, 7, 5, 5}}, {'N', {6, 5, 5, 5, 5}},
    {'O', {2, 5, 5, 5, 2}}, {'P', {6, 5, 6, 4, 4}}, {'Q', {2, 5, 5, 6, 3}}, {'R', {6, 5, 6, 5, 5}},
    {'S', {3, 4, 2, 1, 6}}, {'T', {7, 2, 2, 2, 2}}, {'U', {5, 5, 5, 5, 7}}, {'V', {5, 5, 5, 5, 2}},
    {'W', {5, 5, 7, 7, 5}}, {'X', {5, 5, 2, 5, 5}}, {'Y', {5, 5, 2, 2, 2}}, {'Z', {7, 1, 2, 4, 7}},
    {'-', {0, 0, 7, 0, 0}}, {'+', {0, 2, 7, 2, 0}}, {'.', {0, 0, 0, 0, 2}}, {'/', {1, 1, 2, 4, 4}},
    {'(', {1, 2, 2, 2, 1}}, {')', {4, 2, 2, 2, 4}}, {':', {0, 2, 0, 2, 0}}, {',', {0, 0, 0, 2, 4}},
    {'=', {0, 7, 0, 7, 0}}, {'x', {0, 5, 2, 5, 0}}, {'%', {5, 1, 2, 4, 5}}, {'_', {0, 0, 0, 0, 7}},
};

class Canvas {
public:
    Canvas(int w, int h) : mImage{w, h, std::vector<float>(size_t(w) * h * 4, 1.0f)} {}
    void set(int x, int y, Vec3 c)
    {
        if (x < 0 || y < 0 || x >= mImage.width || y >= mImage.height) return;
        float* p = &mImage.rgba[(size_t(y) * mImage.width + x) * 4];
        p[0] = c.x, p[1] = c.y, p[2] = c.z, p[3] = 1.0f;
    }
    void rect(int x0, int y0, int x1, int y1, Vec3 c)
    {
        for (int y = y0; y <= y1; ++y)
            for (int x = x0; x <= x1; ++x) set(x, y, c);
    }
    void line(double x0, double y0, double x1, double y1, Vec3 c)
    {
        const int n = int(std::max(std::fabs(x1 - x0), std::fabs(y1 - y0))) + 1;
        for (int i = 0; i <= n; ++i) {
            const double t = double(i) / n;
            set(int(std::lround(x0 + (x1 - x0) * t)), int(std::lround(y0 + (y1 - y0) * t)), c);
        }
    }
    /// Text at (x, y) top-left, `scale` pixels per font pixel; returns the width drawn.
    int text(int x, int y, const std::string& s, Vec3 c, int scale = 2, bool vertical = false)
    {
        int pos = 0;
        for (char ch : s) {
            const char u = char(std::toupper(static_cast<unsigned char>(ch)));
            for (const Glyph& g : kFont) {
                if (g.c != u && !(ch == 'x' && g.c == 'x')) continue;
                for (int r = 0; r < 5; ++r)
                    for (int col = 0; col < 3; ++col)
                        if (g.rows[r] & (4 >> col))
                            for (int sy = 0; sy < scale; ++sy)
                                for (int sx = 0; sx < scale; ++sx) {
                                    const int gx = pos + col * scale + sx, gy = r * scale + sy;
                                    if (vertical)
                                        set(x + gy, y - gx, c);
                                    else
                                        set(x + gx, y + gy, c);
                                }
                break;
            }
            pos += 4 * scale;
        }
        return pos;
    }
    Image take() { return std::move(mImage); }

private:
    Image mImage;
};

std::string tickLabel(double v, bool log)
{
    char b[32];
    if (log)
        std::snprintf(b, sizeof b, "1E%d", int(std::lround(v)));
    else
        std::snprintf(b, sizeof b, "%g", v);
    return b;
}

}  // namespace

Vec3 chartColor(int i)
{
    const Vec3 colors[4] = {{0.8f, 0.1f, 0.1f}, {0.1f, 0.5f, 0.1f}, {0.1f, 0.2f, 0.8f}, {0.8f, 0.5f, 0.0f}};
    return colors[((i % 4) + 4) % 4];
}

Image drawChart(const Chart& chart, int width, int height)
{
    Canvas c(width, height);
    const int left = 90, right = width - 200, top = 40, bottom = height - 60;
    const auto tx = [&](double v) { return chart.logX ? std::log10(v) : v; };
    const auto ty = [&](double v) { return chart.logY ? std::log10(v) : v; };
    const auto usable = [&](double x, double y) {
        return std::isfinite(x) && std::isfinite(y) && (!chart.logX || x > 0) &&
               (!chart.logY || y > 0);
    };
    double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
    for (const ChartSeries& s : chart.series)
        for (const auto& [x, y] : s.points)
            if (usable(x, y)) {
                x0 = std::min(x0, tx(x)), x1 = std::max(x1, tx(x));
                y0 = std::min(y0, ty(y)), y1 = std::max(y1, ty(y));
            }
    if (x0 > x1) x0 = 0, x1 = 1, y0 = 0, y1 = 1;
    if (chart.logX) x0 = std::floor(x0), x1 = std::ceil(x1);
    if (chart.logY) y0 = std::floor(y0), y1 = std::ceil(y1);
    if (x1 - x0 < 1e-9) x1 = x0 + 1;
    if (y1 - y0 < 1e-9) y1 = y0 + 1;
    const auto px = [&](double v) { return left + (v - x0) / (x1 - x0) * (right - left); };
    const auto py = [&](double v) { return bottom - (v - y0) / (y1 - y0) * (bottom - top); };
    const Vec3 ink(0.0f), grid(0.8f);
    // Grid and ticks: each power of ten on log axes, 5 divisions otherwise.
    const int nx = chart.logX ? int(x1 - x0) : 5, ny = chart.logY ? int(y1 - y0) : 5;
    for (int i = 0; i <= nx; ++i) {
        const double v = x0 + (x1 - x0) * i / nx;
        c.line(px(v), top, px(v), bottom, grid);
        const std::string l = tickLabel(v, chart.logX);
        c.text(int(px(v)) - int(l.size()) * 4, bottom + 8, l, ink);
    }
    for (int i = 0; i <= ny; ++i) {
        const double v = y0 + (y1 - y0) * i / ny;
        c.line(left, py(v), right, py(v), grid);
        const std::string l = tickLabel(v, chart.logY);
        c.text(left - 10 - int(l.size()) * 8, int(py(v)) - 5, l, ink);
    }
    c.line(left, bottom, right, bottom, ink);
    c.line(left, top, left, bottom, ink);
    c.text(left, 12, chart.title, ink, 3);
    c.text((left + right) / 2 - int(chart.xLabel.size()) * 4, bottom + 30, chart.xLabel, ink);
    c.text(16, (top + bottom) / 2 + int(chart.yLabel.size()) * 4, chart.yLabel, ink, 2, true);
    int legendY = top;
    for (const ChartSeries& s : chart.series) {
        bool havePrev = false;
        double lx = 0, ly = 0;
        for (const auto& [x, y] : s.points) {
            if (!usable(x, y)) {
                havePrev = false;
                continue;
            }
            const double X = px(tx(x)), Y = py(ty(y));
            if (s.connect && havePrev) c.line(lx, ly, X, Y, s.color);
            c.rect(int(X) - 3, int(Y) - 3, int(X) + 3, int(Y) + 3, s.color);
            lx = X, ly = Y, havePrev = true;
        }
        c.rect(right + 20, legendY, right + 32, legendY + 10, s.color);
        c.text(right + 40, legendY, s.name, ink);
        legendY += 20;
    }
    return c.take();
}

}  // namespace vdbm
