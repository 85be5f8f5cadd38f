// The colour of a blackbody: Planck's law integrated against the CIE 1931 2-degree
// colour-matching functions, and XYZ to linear sRGB (D65). Host code: a scene's colours are
// computed once, when it is read, never per sample.
#pragma once

#include "core/math.h"

namespace vdbm {

/// CIE XYZ of a blackbody at `kelvin`, in candela per square metre (Y is its luminance):
/// 683 lm/W * sum over 380..780 nm, 5 nm apart, of Planck's spectral radiance times the
/// colour-matching functions. Kelvin <= 0 gives black.
Vec3 blackbodyXyz(double kelvin);

/// Linear sRGB (Rec. 709 primaries, D65 white) of CIE XYZ; Y = 1 maps to a luminance of 1.
Vec3 linearSrgbFromXyz(Vec3 xyz);

/// The linear sRGB colour of a blackbody at `kelvin` with luminance 1: its chromaticity only.
/// Colours outside sRGB's gamut (below about 1900 K, where the locus passes outside the red
/// primary) lose their negative components; the rest is rescaled to luminance 1.
Vec3 blackbodyColor(double kelvin);

}  // namespace vdbm
