// A progress bar on stderr, drawn only when stderr is a terminal.
#pragma once

#include <chrono>
#include <string>

namespace vdbm {

class ProgressBar {
public:
    ProgressBar(std::string label, bool enabled);
    ~ProgressBar();
    /// Redraws at most ten times a second; fraction in [0, 1]; `note` follows the bar.
    void update(double fraction, const std::string& note = "");
    void finish();

private:
    std::string mLabel;
    bool mEnabled;
    bool mDrawn = false;
    std::chrono::steady_clock::time_point mStart, mLast;
};

}  // namespace vdbm
