// The render benchmark's measure of the frame's copy back: device to host, into pageable
// memory (an Image's vector) and into pinned memory (what the CUDA backend's FrameStage copies
// through).
#pragma once

#include <cstddef>

namespace vdbm {

struct CopyBackRate {
    double pageableGBs = 0.0;  ///< 0 without a device
    double pinnedGBs = 0.0;
};

/// Best of five device-to-host copies of `bytes` into each kind of host memory.
CopyBackRate measureCopyBack(size_t bytes);

}  // namespace vdbm
