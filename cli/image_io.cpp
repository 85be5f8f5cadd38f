#include "cli/image_io.h"

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>

#ifdef VDBMARCH_HAVE_OIIO
#include <OpenImageIO/imageio.h>
#endif

#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <vector>

namespace vdbm {

namespace fs = std::filesystem;

std::string temporaryPathFor(const std::string& path)
{
    const fs::path p(path);
    const fs::path tmp = p.parent_path() / ("." + p.stem().string() + ".tmp" +
                                            std::to_string(::getpid()) + p.extension().string());
    return tmp.string();
}

void publish(const std::string& temporary, const std::string& path)
{
    if (std::rename(temporary.c_str(), path.c_str()) != 0) {
        const std::string why = std::strerror(errno);
        std::remove(temporary.c_str());
        throw ImageError(path + ": cannot write: " + why);
    }
}

namespace {

/// Removes the temporary file unless the write got as far as publishing it.
struct TemporaryFile {
    std::string path;
    bool keep = false;
    ~TemporaryFile()
    {
        if (!keep) std::remove(path.c_str());
    }
};

void checkWritableFolder(const std::string& path)
{
    const fs::path parent = fs::path(path).parent_path();
    std::error_code ec;
    if (!parent.empty() && !fs::is_directory(parent, ec))
        throw ImageError(path + ": folder " + parent.string() + " does not exist");
}

}  // namespace

void writeExr(const std::string& path, const Image& image)
{
    checkWritableFolder(path);
    TemporaryFile tmp{temporaryPathFor(path)};
    try {
        Imf::Header header(image.width, image.height);
        header.compression() = Imf::ZIP_COMPRESSION;
        const char* names[4] = {"R", "G", "B", "A"};
        for (const char* n : names) header.channels().insert(n, Imf::Channel(Imf::FLOAT));
        Imf::OutputFile file(tmp.path.c_str(), header);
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
    publish(tmp.path, path);
    tmp.keep = true;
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

bool pngSupported()
{
#ifdef VDBMARCH_HAVE_OIIO
    return true;
#else
    return false;
#endif
}

void writePng(const std::string& path, const Image& image, float exposure)
{
#ifdef VDBMARCH_HAVE_OIIO
    checkWritableFolder(path);
    const float scale = std::exp2(exposure);
    auto encode = [scale](float linear) {
        float v = linear * scale;
        v = std::isfinite(v) ? std::fmin(std::fmax(v, 0.0f), 1.0f) : 0.0f;
        v = v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.0f / 2.4f) - 0.055f;
        return (unsigned char)std::lround(v * 255.0f);
    };
    std::vector<unsigned char> rgb(size_t(image.width) * image.height * 3);
    for (size_t i = 0; i < size_t(image.width) * image.height; ++i)
        for (int c = 0; c < 3; ++c) rgb[i * 3 + c] = encode(image.rgba[i * 4 + c]);
    TemporaryFile tmp{temporaryPathFor(path)};
    auto out = OIIO::ImageOutput::create(tmp.path);
    if (!out) throw ImageError(path + ": cannot write PNG: " + OIIO::geterror());
    const OIIO::ImageSpec spec(image.width, image.height, 3, OIIO::TypeDesc::UINT8);
    if (!out->open(tmp.path, spec) || !out->write_image(OIIO::TypeDesc::UINT8, rgb.data()) ||
        !out->close())
        throw ImageError(path + ": cannot write PNG: " + out->geterror());
    publish(tmp.path, path);
    tmp.keep = true;
#else
    (void)image;
    (void)exposure;
    throw ImageError(path + ": this build has no PNG support (configure with OpenImageIO)");
#endif
}

void writeTextFile(const std::string& path, const std::string& text)
{
    checkWritableFolder(path);
    TemporaryFile tmp{temporaryPathFor(path)};
    {
        std::ofstream out(tmp.path, std::ios::binary);
        out << text;
        out.close();
        if (!out) throw ImageError(path + ": cannot write");
    }
    publish(tmp.path, path);
    tmp.keep = true;
}

}  // namespace vdbm
