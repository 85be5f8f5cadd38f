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

/// Milliseconds of the CUDA backend's own copy back (copyFrameToHost, march/frame_stage.h) of a
/// `bytes` frame into a pageable vector, with pieces of at least `minPiece` bytes (0: the
/// backend's default): the best of seven, each after 2 ms idle (as after a frame's kernels, the
/// host's threads asleep). -1 without a device or on an error.
double timeStagedCopy(size_t bytes, size_t minPiece);

}  // namespace vdbm
