// Checked CUDA calls for the backend's .cu files: an error throws std::runtime_error naming the
// call, file and line (out of device memory says so).
#pragma once

#include <cuda_runtime.h>

#include <stdexcept>
#include <string>

namespace vdbm {

inline void cudaCheck(cudaError_t err, const char* what, const char* file, int line)
{
    if (err == cudaSuccess) return;
    std::string msg = std::string("CUDA error: ") + cudaGetErrorString(err) + " (" + what + " at " +
                      file + ":" + std::to_string(line) + ")";
    if (err == cudaErrorMemoryAllocation)
        msg = "CUDA: out of device memory (" + std::string(what) + ")";
    throw std::runtime_error(msg);
}

}  // namespace vdbm

/// Every CUDA call and launch goes through this.
#define VDBM_CUDA_CHECK(call) ::vdbm::cudaCheck((call), #call, __FILE__, __LINE__)
