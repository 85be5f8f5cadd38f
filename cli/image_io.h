// Image files. The writers write the file they are given; a run's outputs go through
// OutputFiles (cli/outputs.h), which hands them temporaries and publishes them together.
#pragma once

#include "march/render.h"

#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace vdbm {

class ImageError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

/// One EXR channel beside RGBA, the image's pixels, rows top to bottom ("T.R", "depth.Z").
struct ExrChannel {
    std::string name;
    std::vector<float> values;
};

/// What an EXR header says of the render: OpenEXR's standard worldToCamera and worldToNDC
/// (Imath's row-vector convention: p' = p * M) and string attributes.
struct ExrMetadata {
    float worldToCamera[4][4];
    float worldToNDC[4][4];
    std::vector<std::pair<std::string, std::string>> strings;
};

/// RGBA float EXR (OpenEXR), ZIP compressed, with `channels` beside RGBA and `metadata` in
/// its header where given.
void writeExr(const std::string& path, const Image& image,
              const std::vector<ExrChannel>& channels = {}, const ExrMetadata* metadata = nullptr);

/// Reads an RGBA EXR into a float image (channels R, G, B, A must exist).
Image readExr(const std::string& path);

/// A lat-long environment map's texels, rows top to bottom.
struct EnvironmentImage {
    int width = 0, height = 0;
    std::vector<Vec3> texels;
};
/// Reads an EXR's R, G, B channels (a luminance-only file's Y as grey) as an environment map.
/// Throws ImageError naming the file where it cannot be read, holds neither, or says it is a
/// cube map.
EnvironmentImage readEnvironmentMap(const std::string& path);

/// The environment of a lat-long EXR map (readEnvironmentMap, mapEnvironment) times
/// `intensity`, turned by `rotationDegrees`. Throws ImageError naming the file where it cannot
/// be read or is no lat-long map.
EnvironmentSpec loadEnvironmentMap(const std::string& path, float intensity, float rotationDegrees);

/// The 8-bit sRGB code of a linear value, clamped to [0, 1] (NaN and inf: 0).
unsigned char srgb8(float linear);

/// 8-bit sRGB PNG preview of the radiance scaled by 2^exposure, over black (zlib, no other
/// image library).
void writePng(const std::string& path, const Image& image, float exposure);

/// How an image differs from a reference of the same size, over all RGBA values.
struct ImageDifference {
    double rmse = 0.0, maxError = 0.0;
    double psnr = 0.0;  ///< dB against the reference's peak value; 999 when identical
    double meanRef[4] = {0, 0, 0, 0}, meanImg[4] = {0, 0, 0, 0};  ///< per channel
};
/// Throws ImageError when the sizes differ.
ImageDifference compareImages(const Image& ref, const Image& img);

void writeTextFile(const std::string& path, const std::string& text);

}  // namespace vdbm
