// The CUDA backend's copy of a finished frame into host memory (an Image's pageable vector).
#pragma once

#include <cstddef>

namespace vdbm {

/// Copies `bytes` from device memory into `host` through a ring of four 8 MiB page-locked slots
/// kept for the process: the link fills one slot while every core copies the one before into
/// `host`. Pieces of at least 4 MiB, four or more where the frame holds four such, so a small
/// frame comes back in one; whole float4s each.
/// One plain cudaMemcpy where page-locked memory cannot be had. Throws std::runtime_error on a
/// CUDA error. Safe to call from several threads (one copy at a time).
void copyFrameToHost(float* host, const void* device, size_t bytes);

}  // namespace vdbm
