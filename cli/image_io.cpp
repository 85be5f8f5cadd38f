#include "cli/image_io.h"

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <ImfStandardAttributes.h>
#include <ImfThreading.h>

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

void writeExr(const std::string& path, const Image& image)
{
    checkFolder(path);
    try {
        Imf::Header header(image.width, image.height);
        header.compression() = Imf::ZIP_COMPRESSION;
        const char* names[4] = {"R", "G", "B", "A"};
        for (const char* n : names) header.channels().insert(n, Imf::Channel(Imf::FLOAT));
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

void appendBigEndian(std::vector<unsigned char>& out, uint32_t v)
{
    for (int shift = 24; shift >= 0; shift -= 8) out.push_back((unsigned char)(v >> shift));
}

/// One PNG chunk: length, type, data, CRC-32 of type and data.
void appendChunk(std::vector<unsigned char>& out, const char* type,
                 const std::vector<unsigned char>& data)
{
    appendBigEndian(out, uint32_t(data.size()));
    const size_t start = out.size();
    out.insert(out.end(), type, type + 4);
    out.insert(out.end(), data.begin(), data.end());
    const uLong crc = crc32(0L, out.data() + start, uInt(out.size() - start));
    appendBigEndian(out, uint32_t(crc));
}

}  // namespace

void writePng(const std::string& path, const Image& image, float exposure)
{
    const float scale = std::exp2(exposure);
    auto encode = [scale](float linear) {
        float v = linear * scale;
        v = std::isfinite(v) ? std::fmin(std::fmax(v, 0.0f), 1.0f) : 0.0f;
        v = v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.0f / 2.4f) - 0.055f;
        return (unsigned char)std::lround(v * 255.0f);
    };
    // Rows of 8-bit RGB, each after its filter byte (0: none), deflated by zlib.
    const size_t w = size_t(image.width), h = size_t(image.height), row = 1 + 3 * w;
    std::vector<unsigned char> raw(row * h);
    for (size_t y = 0; y < h; ++y) {
        raw[y * row] = 0;
        for (size_t x = 0; x < w; ++x)
            for (int c = 0; c < 3; ++c)
                raw[y * row + 1 + 3 * x + c] = encode(image.rgba[(y * w + x) * 4 + c]);
    }
    uLongf packedSize = compressBound(uLong(raw.size()));
    std::vector<unsigned char> packed(packedSize);
    if (compress2(packed.data(), &packedSize, raw.data(), uLong(raw.size()), 6) != Z_OK)
        throw ImageError(path + ": cannot write PNG: zlib failed");
    packed.resize(packedSize);

    std::vector<unsigned char> png = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    std::vector<unsigned char> header;
    appendBigEndian(header, uint32_t(w));
    appendBigEndian(header, uint32_t(h));
    header.insert(header.end(), {8, 2, 0, 0, 0});  // 8 bits, RGB, deflate, no filter, progressive
    appendChunk(png, "IHDR", header);
    appendChunk(png, "IDAT", packed);
    appendChunk(png, "IEND", {});

    writeBytes(path, png.data(), png.size());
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
