// The frame's copy-back measure in a build without CUDA: nothing to measure.
#include "bench/copy_gpu.h"

namespace vdbm {

CopyBackRate measureCopyBack(size_t) { return {}; }

double timeStagedCopy(size_t, size_t) { return -1.0; }

}  // namespace vdbm
