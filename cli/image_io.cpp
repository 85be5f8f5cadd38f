#include "cli/image_io.h"

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <ImfStandardAttributes.h>
#include <ImfStringAttribute.h>
#include <ImfThreading.h>

#include <png.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <thread>
#include <utility>
#include <vector>

namespace vdbm {

namespace fs = std::filesystem;

namespace {

/// Refuses, naming the file, a write into a folder that does not exist.
void checkFolder(const std::string& path)
{
    const fs::path parent = fs::path(path).parent_path();
    std::error_code ec;
    if (!parent.empty() && !fs::is_directory(parent, ec))
        throw ImageError(path + ": folder " + parent.string() + " does not exist");
}

}  // namespace

void writeExr(const std::string& path, const Image& image, const std::vector<ExrChannel>& channels,
              const ExrMetadata* metadata)
{
    checkFolder(path);
    const size_t pixels = size_t(image.width) * image.height;
    for (const ExrChannel& c : channels)
        if (c.values.size() != pixels)
            throw ImageError(path + ": channel " + c.name + " has " +
                             std::to_string(c.values.size()) + " values for " +
                             std::to_string(pixels) + " pixels");
    try {
        Imf::Header header(image.width, image.height);
        header.compression() = Imf::ZIP_COMPRESSION;
        const char* names[4] = {"R", "G", "B", "A"};
        for (const char* n : names) header.channels().insert(n, Imf::Channel(Imf::FLOAT));
        for (const ExrChannel& c : channels)
            header.channels().insert(c.name, Imf::Channel(Imf::FLOAT));
        if (metadata) {
            Imf::addWorldToCamera(header, Imath::M44f(metadata->worldToCamera));
            Imf::addWorldToNDC(header, Imath::M44f(metadata->worldToNDC));
            for (const auto& [key, value] : metadata->strings)
                header.insert(key, Imf::StringAttribute(value));
        }
        // Compress the scanline blocks on every core (OpenEXR's pool, started once).
        static const bool pool =
            (Imf::setGlobalThreadCount(int(std::max(1u, std::thread::hardware_concurrency()))),
             true);
        (void)pool;
        Imf::OutputFile file(path.c_str(), header);
        Imf::FrameBuffer fb;
        const size_t xStride = 4 * sizeof(float), yStride = xStride * size_t(image.width);
        for (int c = 0; c < 4; ++c)
            fb.insert(names[c],
                      Imf::Slice(Imf::FLOAT, (char*)(image.rgba.data() + c), xStride, yStride));
        for (const ExrChannel& c : channels)
            fb.insert(c.name, Imf::Slice(Imf::FLOAT, (char*)c.values.data(), sizeof(float),
                                         sizeof(float) * size_t(image.width)));
        file.setFrameBuffer(fb);
        file.writePixels(image.height);
    } catch (const std::exception& e) {
        throw ImageError(path + ": cannot write EXR: " + e.what());
    }
}

Image readExr(const std::string& path)
{
    try {
        Imf::InputFile file(path.c_str());
        const Imath::Box2i dw = file.header().dataWindow();
        Image image;
        image.width = dw.max.x - dw.min.x + 1;
        image.height = dw.max.y - dw.min.y + 1;
        image.rgba.assign(size_t(image.width) * image.height * 4, 0.0f);
        const char* names[4] = {"R", "G", "B", "A"};
        Imf::FrameBuffer fb;
        const size_t xStride = 4 * sizeof(float), yStride = xStride * size_t(image.width);
        char* base =
            (char*)image.rgba.data() - (size_t(dw.min.x) * xStride + size_t(dw.min.y) * yStride);
        for (int c = 0; c < 4; ++c) {
            if (!file.header().channels().findChannel(names[c]))
                throw ImageError(std::string("no channel ") + names[c]);
            fb.insert(names[c], Imf::Slice(Imf::FLOAT, base + c * sizeof(float), xStride, yStride));
        }
        file.setFrameBuffer(fb);
        file.readPixels(dw.min.y, dw.max.y);
        return image;
    } catch (const std::exception& e) {
        throw ImageError(path + ": cannot read EXR: " + e.what());
    }
}

EnvironmentImage readEnvironmentMap(const std::string& path)
{
    EnvironmentImage map;
    try {
        Imf::InputFile file(path.c_str());
        const Imf::Header& header = file.header();
        if (Imf::hasEnvmap(header) && Imf::envmap(header) == Imf::ENVMAP_CUBE)
            throw ImageError("a cube map; the environment takes a lat-long map");
        const Imath::Box2i dw = header.dataWindow();
        map.width = dw.max.x - dw.min.x + 1;
        map.height = dw.max.y - dw.min.y + 1;
        map.texels.assign(size_t(map.width) * size_t(map.height), Vec3(0.0f));
        const Imf::ChannelList& channels = header.channels();
        const bool rgb =
            channels.findChannel("R") && channels.findChannel("G") && channels.findChannel("B");
        if (!rgb && !channels.findChannel("Y"))
            throw ImageError("no R, G, B channels (nor a luminance Y)");
        const size_t xStride = sizeof(Vec3), yStride = xStride * size_t(map.width);
        char* base = reinterpret_cast<char*>(map.texels.data()) -
                     (size_t(dw.min.x) * xStride + size_t(dw.min.y) * yStride);
        Imf::FrameBuffer fb;
        const char* names[3] = {"R", "G", "B"};
        for (int c = 0; c < (rgb ? 3 : 1); ++c)
            fb.insert(rgb ? names[c] : "Y",
                      Imf::Slice(Imf::FLOAT, base + c * sizeof(float), xStride, yStride));
        file.setFrameBuffer(fb);
        file.readPixels(dw.min.y, dw.max.y);
        if (!rgb)
            for (Vec3& t : map.texels) t = Vec3(t.x);
    } catch (const std::exception& e) {
        throw ImageError(path + ": cannot read the environment map: " + e.what());
    }
    return map;
}

EnvironmentSpec loadEnvironmentMap(const std::string& path, float intensity, float rotationDegrees)
{
    EnvironmentImage image = readEnvironmentMap(path);
    try {
        return mapEnvironment(std::move(image.texels), image.width, image.height, intensity,
                              rotationDegrees);
    } catch (const std::invalid_argument& e) {
        throw ImageError(path + ": " + e.what());
    }
}

namespace {

void writeBytes(const std::string& path, const void* data, size_t size)
{
    checkFolder(path);
    std::ofstream out(path, std::ios::binary);
    out.write(static_cast<const char*>(data), std::streamsize(size));
    out.close();
    if (!out) throw ImageError(path + ": cannot write: " + std::strerror(errno));
}

/// libpng's errors: the message is kept for the caller, then libpng's longjmp returns to
/// encodePng.
void pngError(png_structp png, png_const_charp message)
{
    std::snprintf(static_cast<char*>(png_get_error_ptr(png)), 256, "%s", message);
    png_longjmp(png, 1);
}

void pngAppend(png_structp png, png_bytep data, png_size_t size)
{
    auto* out = static_cast<std::vector<unsigned char>*>(png_get_io_ptr(png));
    out->insert(out->end(), data, data + size);
}

/// 8-bit RGB rows into a PNG in memory. The "up" filter with run-length deflate: 6x faster
/// than libpng's default filters for 17% more bytes on a rendered 1920x1080 frame.
bool encodePng(const unsigned char* rgb, size_t width, size_t height,
               std::vector<unsigned char>& out, char (&error)[256])
{
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, error, pngError, nullptr);
    png_infop info = png ? png_create_info_struct(png) : nullptr;
    if (!info) {
        png_destroy_write_struct(&png, nullptr);
        std::snprintf(error, sizeof error, "out of memory");
        return false;
    }
    if (setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &info);
        return false;
    }
    png_set_write_fn(png, &out, pngAppend, nullptr);
    png_set_IHDR(png, info, png_uint_32(width), png_uint_32(height), 8, PNG_COLOR_TYPE_RGB,
                 PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_set_filter(png, 0, PNG_FILTER_UP);
    png_set_compression_strategy(png, Z_RLE);
    png_write_info(png, info);
    for (size_t y = 0; y < height; ++y)
        png_write_row(png, const_cast<png_bytep>(rgb + y * width * 3));
    png_write_end(png, nullptr);
    png_destroy_write_struct(&png, &info);
    return true;
}

}  // namespace

unsigned char srgb8(float linear)
{
    float v = std::isfinite(linear) ? std::fmin(std::fmax(linear, 0.0f), 1.0f) : 0.0f;
    v = v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.0f / 2.4f) - 0.055f;
    return (unsigned char)std::lround(v * 255.0f);
}

void writePng(const std::string& path, const Image& image, float exposure)
{
    const float scale = std::exp2(exposure);
    const size_t w = size_t(image.width), h = size_t(image.height);
    std::vector<unsigned char> rgb(w * h * 3);
    for (size_t p = 0; p < w * h; ++p)
        for (int c = 0; c < 3; ++c) rgb[p * 3 + c] = srgb8(image.rgba[p * 4 + c] * scale);

    std::vector<unsigned char> encoded;
    char error[256] = "";
    if (!encodePng(rgb.data(), w, h, encoded, error))
        throw ImageError(path + ": cannot write PNG: " + error);
    writeBytes(path, encoded.data(), encoded.size());
}

ImageDifference compareImages(const Image& ref, const Image& img)
{
    if (ref.width != img.width || ref.height != img.height)
        throw ImageError("images differ in size: " + std::to_string(ref.width) + "x" +
                         std::to_string(ref.height) + " and " + std::to_string(img.width) + "x" +
                         std::to_string(img.height));
    ImageDifference d;
    double sum = 0.0, peak = 0.0;
    for (size_t i = 0; i < ref.rgba.size(); ++i) {
        const double e = double(img.rgba[i]) - double(ref.rgba[i]);
        sum += e * e;
        d.maxError = std::max(d.maxError, std::fabs(e));
        peak = std::max(peak, double(ref.rgba[i]));
        d.meanRef[i % 4] += ref.rgba[i];
        d.meanImg[i % 4] += img.rgba[i];
    }
    const double pixels = double(std::max<size_t>(1, ref.rgba.size() / 4));
    for (int c = 0; c < 4; ++c) d.meanRef[c] /= pixels, d.meanImg[c] /= pixels;
    d.rmse = std::sqrt(sum / double(std::max<size_t>(1, ref.rgba.size())));
    d.psnr = d.rmse > 0.0 ? 20.0 * std::log10(std::max(peak, 1e-30) / d.rmse) : 999.0;
    return d;
}

void writeTextFile(const std::string& path, const std::string& text)
{
    writeBytes(path, text.data(), text.size());
}

}  // namespace vdbm
