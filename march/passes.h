// Progressive rendering: a frame's samples in passes of one sample per pixel, with the running
// estimate's noise after each, so that a user can stop when it is good enough, or give a time.
#pragma once

#include "march/render.h"

#include <functional>

namespace vdbm {

/// After each pass: samples per pixel done, of `total`, and the estimate's relative noise
/// (passes.h, PassAccumulator::relativeError; 0 before the second pass).
using PassFn = std::function<void(int done, int total, double relativeError)>;

/// Renders one pass: the job with its march settings' spp, firstSample and pixelSamples set.
using RenderPassFn = std::function<RenderStats(const RenderJob&, Image&)>;

/// The sums of a progressive render's passes, per pixel: RGBA, and the luminance and its
/// square (for the noise).
class PassAccumulator {
public:
    PassAccumulator(int width, int height);
    void add(const Image& pass);
    int passes() const { return mPasses; }
    /// An estimate of the mean's RMS error over its RMS value, from the passes' spread: the
    /// root of the pixels' mean variance of their mean, over the root of their mean square.
    double relativeError() const;
    /// The mean of the passes added.
    void mean(Image& image) const;

private:
    int mWidth, mHeight, mPasses = 0;
    std::vector<double> mSum, mLuminance, mLuminance2;
};

/// Renders job.march.spp samples per pixel in passes of one (renderPass on a job whose
/// firstSample is the pass), reporting after each; past `timeLimit` seconds (> 0) it stops
/// after the pass that crossed it. The image is the mean of the passes taken, the same
/// estimate as one render of their samples (not bit for bit: the sums are rounded
/// differently). The stats add the passes' samples and seconds; `samplesPerPixel` is how many
/// were taken.
RenderStats renderInPasses(const RenderJob& job, Image& image, double timeLimit,
                           const RenderPassFn& renderPass, const PassFn& report,
                           int& samplesPerPixel);

}  // namespace vdbm
