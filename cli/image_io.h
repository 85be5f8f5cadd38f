// Image files. Every writer goes through a temporary file in the target's folder and a rename,
// so a failed or interrupted write never leaves a partial file under the final name.
#pragma once

#include "march/render.h"

#include <stdexcept>
#include <string>

namespace vdbm {

class ImageError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

/// RGBA float EXR (OpenEXR), ZIP compressed.
void writeExr(const std::string& path, const Image& image);

/// Reads an RGBA EXR into a float image (channels R, G, B, A must exist).
Image readExr(const std::string& path);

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

/// Writes `text` to `path` atomically.
void writeTextFile(const std::string& path, const std::string& text);

/// Temporary name beside `path` with the same extension, and the rename that publishes it.
std::string temporaryPathFor(const std::string& path);
void publish(const std::string& temporary, const std::string& path);

}  // namespace vdbm
