// The frame's copy back, timed into pageable and into pinned host memory (bench/copy_gpu.h).
#include "bench/copy_gpu.h"

#include <cuda_runtime.h>

#include <algorithm>
#include <chrono>
#include <vector>

namespace vdbm {

namespace {

/// The best of five copies of `bytes` from `device` to `host`, in GB/s; 0 if a copy fails.
double bestRate(void* host, const void* device, size_t bytes)
{
    double best = 0.0;
    for (int rep = 0; rep < 5; ++rep) {
        const auto start = std::chrono::steady_clock::now();
        if (cudaMemcpy(host, device, bytes, cudaMemcpyDeviceToHost) != cudaSuccess) return 0.0;
        const double s =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        best = std::max(best, double(bytes) / s / 1e9);
    }
    return best;
}

}  // namespace

CopyBackRate measureCopyBack(size_t bytes)
{
    CopyBackRate r;
    void* device = nullptr;
    if (bytes == 0 || cudaMalloc(&device, bytes) != cudaSuccess) {
        cudaGetLastError();
        return r;
    }
    if (cudaMemset(device, 0, bytes) != cudaSuccess) {
        cudaGetLastError();
        cudaFree(device);
        return r;
    }
    std::vector<char> pageable(bytes, 1);  // touched, as a reused Image's pages are
    r.pageableGBs = bestRate(pageable.data(), device, bytes);
    void* pinned = nullptr;
    if (cudaMallocHost(&pinned, bytes) == cudaSuccess) {
        r.pinnedGBs = bestRate(pinned, device, bytes);
        cudaFreeHost(pinned);
    }
    cudaGetLastError();
    cudaFree(device);
    return r;
}

}  // namespace vdbm
