// The attenuation microbenchmark on the device: many threads each run the same benchMarch as
// the CPU; ns per step is the kernel's time over all steps of all threads (device throughput).
#include "march/attenuation_bench.h"

#include <cuda_runtime.h>

#include <algorithm>

namespace vdbm {

namespace {

template <Attenuation A>
__global__ void attenuationKernel(int steps, float sigmaDt, bool readEveryStep, int threads,
                                  float* out)
{
    const int i = blockIdx.x * blockDim.x + threadIdx.x;
    if (i >= threads) return;
    float check = 0.0f;
    const float t = benchMarch<A>(steps, sigmaDt, readEveryStep, check);
    if (i == 0 || check == -1.0f) out[i == 0 ? 0 : 1] = t;  // keeps the march alive
}

}  // namespace

std::vector<AttenuationResult> benchAttenuationCuda(const std::vector<int>& stepsList,
                                                    const std::vector<double>& taus,
                                                    std::string& why)
{
    std::vector<AttenuationResult> out;
    int count = 0;
    if (cudaGetDeviceCount(&count) != cudaSuccess || count == 0) {
        cudaGetLastError();
        why = "no CUDA device";
        return out;
    }
    float* dOut = nullptr;
    if (cudaMalloc(&dOut, 2 * sizeof(float)) != cudaSuccess) {
        why = "device allocation failed";
        return out;
    }
    cudaEvent_t a, b;
    cudaEventCreate(&a);
    cudaEventCreate(&b);
    for (int n : stepsList)
        for (double tau : taus) {
            const float sdt = sigmaDtFor(n, tau);
            const double exact = exactTransmittance(n, sdt);
            const int threads =
                int(std::clamp(double(1 << 28) / n, double(1 << 14), double(1 << 22)));
            for (const auto& variant : kAttenuationNames) {
                dispatchAttenuation(variant.value, [&](auto tag) {
                    constexpr Attenuation A = decltype(tag)::value;
                    AttenuationResult r = attenuationCase(A, "cuda", n, tau, exact);
                    for (int mode = 0; mode < 2; ++mode) {
                        float best = 1e30f;
                        for (int rep = 0; rep < 3; ++rep) {
                            cudaEventRecord(a);
                            attenuationKernel<A>
                                <<<(threads + 127) / 128, 128>>>(n, sdt, mode == 1, threads, dOut);
                            cudaEventRecord(b);
                            cudaEventSynchronize(b);
                            float ms = 0.0f;
                            cudaEventElapsedTime(&ms, a, b);
                            best = std::min(best, ms);
                        }
                        (mode ? r.nsReadEveryStep : r.nsAccumulate) =
                            double(best) * 1e6 / (double(threads) * n);
                    }
                    float t = 0.0f;
                    cudaMemcpy(&t, dOut, sizeof t, cudaMemcpyDeviceToHost);
                    r.t = t;
                    r.relError = attenuationRelError(t, exact);
                    out.push_back(r);
                    return 0;
                });
            }
        }
    const cudaError_t err = cudaGetLastError();
    if (err != cudaSuccess) {
        why = cudaGetErrorString(err);
        out.clear();
    }
    cudaEventDestroy(a);
    cudaEventDestroy(b);
    cudaFree(dOut);
    return out;
}

}  // namespace vdbm
