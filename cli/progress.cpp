#include "cli/progress.h"

#include <unistd.h>

#include <cstdio>

namespace vdbm {

ProgressBar::ProgressBar(std::string label, bool enabled)
    : mLabel(std::move(label)),
      mEnabled(enabled && ::isatty(2)),
      mStart(std::chrono::steady_clock::now()),
      mLast(mStart)
{
}

ProgressBar::~ProgressBar() { finish(); }

void ProgressBar::update(double fraction, const std::string& note)
{
    if (!mEnabled) return;
    const auto now = std::chrono::steady_clock::now();
    if (mDrawn && fraction < 1.0 && now - mLast < std::chrono::milliseconds(100)) return;
    mLast = now;
    mDrawn = true;
    constexpr int kWidth = 30;
    const int filled = int(fraction * kWidth + 0.5);
    const double elapsed = std::chrono::duration<double>(now - mStart).count();
    char bar[kWidth + 1];
    for (int i = 0; i < kWidth; ++i) bar[i] = i < filled ? '#' : '.';
    bar[kWidth] = 0;
    std::fprintf(stderr, "\r%s [%s] %3d%%  %.1fs", mLabel.c_str(), bar, int(fraction * 100.0 + 0.5),
                 elapsed);
    if (fraction > 0.02 && fraction < 1.0)
        std::fprintf(stderr, "  (%.0fs left)", elapsed * (1.0 - fraction) / fraction);
    if (!note.empty()) std::fprintf(stderr, "  %s", note.c_str());
    std::fprintf(stderr, "\033[K");
    std::fflush(stderr);
}

void ProgressBar::finish()
{
    if (mEnabled && mDrawn) std::fprintf(stderr, "\r\033[K");
    mDrawn = false;
}

}  // namespace vdbm
