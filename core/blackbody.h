// The colour of a blackbody: Planck's law integrated against the CIE 1931 2-degree
// colour-matching functions, and XYZ to linear sRGB (D65). Host code (the table entries are
// plain data, read on both backends): a scene's colours, and
// the table that samples look temperatures up in, are computed once, when it is read.
#pragma once

#include "core/math.h"

#include <vector>

namespace vdbm {

/// CIE XYZ of a blackbody at `kelvin`, in candela per square metre (Y is its luminance):
/// 683 lm/W * sum over 380..780 nm, 5 nm apart, of Planck's spectral radiance times the
/// colour-matching functions. Kelvin <= 0 gives black.
Vec3 blackbodyXyz(double kelvin);

/// Linear sRGB (Rec. 709 primaries, D65 white) of CIE XYZ; Y = 1 maps to a luminance of 1.
Vec3 linearSrgbFromXyz(Vec3 xyz);

/// The linear sRGB colour of a blackbody at `kelvin` with luminance 1: its chromaticity only.
/// Colours outside sRGB's gamut (below about 1900 K, where the locus passes outside the red
/// primary) lose their negative components; the rest is rescaled to luminance 1. Black where
/// the luminance is below 1e-30 (below about 230 K), too faint for a colour in float.
Vec3 blackbodyColor(double kelvin);

/// One temperature of a blackbody table: the colour of luminance 1 (blackbodyColor) and the
/// natural log of the luminance relative to the table's top temperature (at most 0; -200, where
/// exp gives 0 in float, for black).
struct BlackbodyEntry {
    Vec3 color;
    float logLuminance = -200.0f;
};

/// A blackbody at `entries` (at least 2) temperatures evenly spaced from 0 to `topKelvin` (>
/// 0), for lookup per sample: the radiance at T is color * exp(logLuminance), colour and
/// luminance interpolated apart (the luminance ratio exp(-c (1/T - 1/top)) would bend too much
/// between entries for linear interpolation of RGB where it is faint).
std::vector<BlackbodyEntry> blackbodyTable(double topKelvin, int entries);

}  // namespace vdbm
