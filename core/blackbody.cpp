#include "core/blackbody.h"

#include <algorithm>
#include <cmath>

namespace vdbm {
namespace {

/// The CIE 1931 2-degree standard observer's x-bar, y-bar, z-bar, 380 to 780 nm every 5 nm
/// (the abridged table of CIE 015:2018, Colorimetry).
constexpr float kCie1931[81][3] = {
    {0.001368, 0.000039, 0.006450},  // 380 nm
    {0.002236, 0.000064, 0.010550},  // 385 nm
    {0.004243, 0.000120, 0.020050},  // 390 nm
    {0.007650, 0.000217, 0.036210},  // 395 nm
    {0.014310, 0.000396, 0.067850},  // 400 nm
    {0.023190, 0.000640, 0.110200},  // 405 nm
    {0.043510, 0.001210, 0.207400},  // 410 nm
    {0.077630, 0.002180, 0.371300},  // 415 nm
    {0.134380, 0.004000, 0.645600},  // 420 nm
    {0.214770, 0.007300, 1.039050},  // 425 nm
    {0.283900, 0.011600, 1.385600},  // 430 nm
    {0.328500, 0.016840, 1.622960},  // 435 nm
    {0.348280, 0.023000, 1.747060},  // 440 nm
    {0.348060, 0.029800, 1.782600},  // 445 nm
    {0.336200, 0.038000, 1.772110},  // 450 nm
    {0.318700, 0.048000, 1.744100},  // 455 nm
    {0.290800, 0.060000, 1.669200},  // 460 nm
    {0.251100, 0.073900, 1.528100},  // 465 nm
    {0.195360, 0.090980, 1.287640},  // 470 nm
    {0.142100, 0.112600, 1.041900},  // 475 nm
    {0.095640, 0.139020, 0.812950},  // 480 nm
    {0.058010, 0.169300, 0.616200},  // 485 nm
    {0.032010, 0.208020, 0.465180},  // 490 nm
    {0.014700, 0.258600, 0.353300},  // 495 nm
    {0.004900, 0.323000, 0.272000},  // 500 nm
    {0.002400, 0.407300, 0.212300},  // 505 nm
    {0.009300, 0.503000, 0.158200},  // 510 nm
    {0.029100, 0.608200, 0.111700},  // 515 nm
    {0.063270, 0.710000, 0.078250},  // 520 nm
    {0.109600, 0.793200, 0.057250},  // 525 nm
    {0.165500, 0.862000, 0.042160},  // 530 nm
    {0.225750, 0.914850, 0.029840},  // 535 nm
    {0.290400, 0.954000, 0.020300},  // 540 nm
    {0.359700, 0.980300, 0.013400},  // 545 nm
    {0.433450, 0.994950, 0.008750},  // 550 nm
    {0.512050, 1.000000, 0.005750},  // 555 nm
    {0.594500, 0.995000, 0.003900},  // 560 nm
    {0.678400, 0.978600, 0.002750},  // 565 nm
    {0.762100, 0.952000, 0.002100},  // 570 nm
    {0.842500, 0.915400, 0.001800},  // 575 nm
    {0.916300, 0.870000, 0.001650},  // 580 nm
    {0.978600, 0.816300, 0.001400},  // 585 nm
    {1.026300, 0.757000, 0.001100},  // 590 nm
    {1.056700, 0.694900, 0.001000},  // 595 nm
    {1.062200, 0.631000, 0.000800},  // 600 nm
    {1.045600, 0.566800, 0.000600},  // 605 nm
    {1.002600, 0.503000, 0.000340},  // 610 nm
    {0.938400, 0.441200, 0.000240},  // 615 nm
    {0.854450, 0.381000, 0.000190},  // 620 nm
    {0.751400, 0.321000, 0.000100},  // 625 nm
    {0.642400, 0.265000, 0.000050},  // 630 nm
    {0.541900, 0.217000, 0.000030},  // 635 nm
    {0.447900, 0.175000, 0.000020},  // 640 nm
    {0.360800, 0.138200, 0.000010},  // 645 nm
    {0.283500, 0.107000, 0.000000},  // 650 nm
    {0.218700, 0.081600, 0.000000},  // 655 nm
    {0.164900, 0.061000, 0.000000},  // 660 nm
    {0.121200, 0.044580, 0.000000},  // 665 nm
    {0.087400, 0.032000, 0.000000},  // 670 nm
    {0.063600, 0.023200, 0.000000},  // 675 nm
    {0.046770, 0.017000, 0.000000},  // 680 nm
    {0.032900, 0.011920, 0.000000},  // 685 nm
    {0.022700, 0.008210, 0.000000},  // 690 nm
    {0.015840, 0.005723, 0.000000},  // 695 nm
    {0.011359, 0.004102, 0.000000},  // 700 nm
    {0.008111, 0.002929, 0.000000},  // 705 nm
    {0.005790, 0.002091, 0.000000},  // 710 nm
    {0.004109, 0.001484, 0.000000},  // 715 nm
    {0.002899, 0.001047, 0.000000},  // 720 nm
    {0.002049, 0.000740, 0.000000},  // 725 nm
    {0.001440, 0.000520, 0.000000},  // 730 nm
    {0.001000, 0.000361, 0.000000},  // 735 nm
    {0.000690, 0.000249, 0.000000},  // 740 nm
    {0.000476, 0.000172, 0.000000},  // 745 nm
    {0.000332, 0.000120, 0.000000},  // 750 nm
    {0.000235, 0.000085, 0.000000},  // 755 nm
    {0.000166, 0.000060, 0.000000},  // 760 nm
    {0.000117, 0.000042, 0.000000},  // 765 nm
    {0.000083, 0.000030, 0.000000},  // 770 nm
    {0.000059, 0.000021, 0.000000},  // 775 nm
    {0.000042, 0.000015, 0.000000},  // 780 nm
};

}  // namespace

Vec3 blackbodyXyz(double kelvin)
{
    if (!(kelvin > 0.0)) return Vec3(0.0f);
    constexpr double h = 6.62607015e-34, c = 2.99792458e8, k = 1.380649e-23;  // SI, exact
    constexpr double step = 5e-9;                                             // metres
    double X = 0.0, Y = 0.0, Z = 0.0;
    for (int i = 0; i < 81; ++i) {
        const double lambda = (380.0 + 5.0 * i) * 1e-9;
        const double exponent = h * c / (lambda * k * kelvin);
        if (exponent > 700.0) continue;  // exp overflows; the radiance is 0 in double
        // Spectral radiance, W / (sr m^2 m).
        const double radiance = 2.0 * h * c * c / std::pow(lambda, 5) / std::expm1(exponent);
        X += radiance * kCie1931[i][0];
        Y += radiance * kCie1931[i][1];
        Z += radiance * kCie1931[i][2];
    }
    const double lumens = 683.0 * step;  // lm/W times the 5 nm quadrature weight
    return {float(X * lumens), float(Y * lumens), float(Z * lumens)};
}

Vec3 linearSrgbFromXyz(Vec3 xyz)
{
    return {3.2404542f * xyz.x - 1.5371385f * xyz.y - 0.4985314f * xyz.z,
            -0.9692660f * xyz.x + 1.8760108f * xyz.y + 0.0415560f * xyz.z,
            0.0556434f * xyz.x - 0.2040259f * xyz.y + 1.0572252f * xyz.z};
}

Vec3 blackbodyColor(double kelvin)
{
    const Vec3 xyz = blackbodyXyz(kelvin);
    // Below about 230 K the luminance falls under 1e-30, too faint for a colour in float: black.
    if (!(xyz.y > 1e-30f)) return Vec3(0.0f);
    Vec3 rgb = linearSrgbFromXyz(xyz * (1.0f / xyz.y));
    rgb = {std::fmax(rgb.x, 0.0f), std::fmax(rgb.y, 0.0f), std::fmax(rgb.z, 0.0f)};
    // Rec. 709 luminance weights: the second row of sRGB's RGB-to-XYZ matrix.
    const float luminance = 0.2126729f * rgb.x + 0.7151522f * rgb.y + 0.0721750f * rgb.z;
    return rgb * (1.0f / luminance);
}

std::vector<BlackbodyEntry> blackbodyTable(double topKelvin, int entries)
{
    std::vector<BlackbodyEntry> table(static_cast<size_t>(entries));
    const double top = blackbodyXyz(topKelvin).y;
    for (int i = 1; i < entries; ++i) {
        const double kelvin = topKelvin * i / (entries - 1);
        BlackbodyEntry& e = table[size_t(i)];
        e.color = blackbodyColor(kelvin);
        const double y = blackbodyXyz(kelvin).y;
        if (maxComponent(e.color) > 0.0f && y > 0.0)
            e.logLuminance = float(std::max(-200.0, std::log(y / top)));
    }
    return table;
}

}  // namespace vdbm
