// The frame's copy back, timed into pageable and into pinned host memory (bench/copy_gpu.h).
#include "bench/copy_gpu.h"
#include "march/frame_stage.h"

#include <cuda_runtime.h>

#include <algorithm>
#include <chrono>
#include <exception>
#include <thread>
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

double timeStagedCopy(size_t bytes, size_t minPiece)
{
    void* device = nullptr;
    if (bytes == 0 || cudaMalloc(&device, bytes) != cudaSuccess) {
        cudaGetLastError();
        return -1.0;
    }
    double best = -1.0;
    try {
        std::vector<float> host((bytes + sizeof(float) - 1) / sizeof(float), 1.0f);
        if (cudaMemset(device, 0, bytes) == cudaSuccess) {
            for (int rep = 0; rep < 8; ++rep) {  // the first is a warm-up
                std::this_thread::sleep_for(std::chrono::milliseconds(2));
                const auto start = std::chrono::steady_clock::now();
                copyFrameToHost(host.data(), device, bytes, minPiece);
                const double ms = std::chrono::duration<double, std::milli>(
                                      std::chrono::steady_clock::now() - start)
                                      .count();
                if (rep > 0 && (best < 0.0 || ms < best)) best = ms;
            }
        }
    } catch (const std::exception&) {
        best = -1.0;
    }
    cudaGetLastError();
    cudaFree(device);
    return best;
}

}  // namespace vdbm
