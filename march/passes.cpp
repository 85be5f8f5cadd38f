#include "march/passes.h"

#include <algorithm>
#include <chrono>
#include <cmath>

namespace vdbm {

PassAccumulator::PassAccumulator(int width, int height)
    : mWidth(width),
      mHeight(height),
      mSum(size_t(width) * height * 4, 0.0),
      mLuminance(size_t(width) * height, 0.0),
      mLuminance2(size_t(width) * height, 0.0)
{
}

void PassAccumulator::add(const Image& pass)
{
    const size_t pixels = mLuminance.size();
    for (size_t p = 0; p < pixels; ++p) {
        const float* v = &pass.rgba[p * 4];
        for (int c = 0; c < 4; ++c) mSum[p * 4 + c] += v[c];
        const double y = luminance(Vec3(v[0], v[1], v[2]));
        mLuminance[p] += y;
        mLuminance2[p] += y * y;
    }
    ++mPasses;
}

double PassAccumulator::relativeError() const
{
    if (mPasses < 2) return 0.0;
    const double n = mPasses;
    double variance = 0.0, square = 0.0;
    for (size_t p = 0; p < mLuminance.size(); ++p) {
        const double mean = mLuminance[p] / n;
        // The variance of one pass (unbiased), over n for the mean's.
        variance += std::max(0.0, (mLuminance2[p] - n * mean * mean) / (n - 1.0)) / n;
        square += mean * mean;
    }
    return square > 0.0 ? std::sqrt(variance / square) : 0.0;
}

void PassAccumulator::mean(Image& image) const
{
    image.width = mWidth;
    image.height = mHeight;
    image.rgba.resize(mSum.size());
    const double inv = mPasses > 0 ? 1.0 / mPasses : 0.0;
    for (size_t i = 0; i < mSum.size(); ++i) image.rgba[i] = float(mSum[i] * inv);
}

RenderStats renderInPasses(const RenderJob& job, Image& image, double timeLimit,
                           const RenderPassFn& renderPass, const PassFn& report,
                           int& samplesPerPixel)
{
    const auto start = std::chrono::steady_clock::now();
    const int total = std::max(1, job.march.spp);
    PassAccumulator sums(job.region().width, job.region().height);
    RenderStats stats;
    RenderJob pass = job;
    pass.march.spp = 1;
    pass.march.pixelSamples = total;
    Image one;
    for (int k = 0; k < total; ++k) {
        pass.march.firstSample = job.march.firstSample + k;
        const RenderStats s = renderPass(pass, one);
        sums.add(one);
        if (k == 0) {
            stats = s;
        } else {
            stats.densitySamples += s.densitySamples;
            stats.shadowSamples += s.shadowSamples;
            stats.seconds += s.seconds;
            stats.setupSeconds += s.setupSeconds;
            stats.kernelSeconds += s.kernelSeconds;
            stats.launchSeconds += s.launchSeconds;
            stats.copySeconds += s.copySeconds;
        }
        if (report) report(k + 1, total, sums.relativeError());
        const double spent =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        if (timeLimit > 0.0 && spent >= timeLimit) break;
    }
    samplesPerPixel = sums.passes();
    sums.mean(image);
    return stats;
}

}  // namespace vdbm
