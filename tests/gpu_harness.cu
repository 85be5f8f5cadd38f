// Test harness for the GPU tests: runs the integrator's marchRay on the device over a list of
// rays (the same function the render kernel calls), so device transmittance can be checked
// against closed forms ray by ray.
#include "gpu_harness.h"

#include <cuda_runtime.h>

#include <stdexcept>
#include <string>

namespace vdbm::test {

namespace {

void check(cudaError_t e, const char* what)
{
    if (e != cudaSuccess)
        throw std::runtime_error(std::string(what) + ": " + cudaGetErrorString(e));
}

template <Attenuation A, class Field>
__global__ void transmittanceKernel(const Field field, const SceneView view, const Ray* rays, int n,
                                    float* out)
{
    const int i = blockIdx.x * blockDim.x + threadIdx.x;
    if (i >= n) return;
    const auto& density = makeSampler(field);
    out[i] = marchRay<A>(density, view, rays[i], uint32_t(i), NoInscatter{}).transmittance.x;
}

template <class Field>
std::vector<float> run(const Field& field, const SceneView& view, const std::vector<Ray>& rays,
                       Attenuation a)
{
    Ray* dRays = nullptr;
    float* dOut = nullptr;
    const int n = int(rays.size());
    check(cudaMalloc(&dRays, n * sizeof(Ray)), "cudaMalloc");
    check(cudaMalloc(&dOut, n * sizeof(float)), "cudaMalloc");
    check(cudaMemcpy(dRays, rays.data(), n * sizeof(Ray), cudaMemcpyHostToDevice), "cudaMemcpy");
    dispatchAttenuation(a, [&](auto tag) {
        transmittanceKernel<decltype(tag)::value>
            <<<(n + 127) / 128, 128>>>(field, view, dRays, n, dOut);
        return 0;
    });
    check(cudaGetLastError(), "launch");
    std::vector<float> out(n);
    check(cudaMemcpy(out.data(), dOut, n * sizeof(float), cudaMemcpyDeviceToHost), "cudaMemcpy");
    cudaFree(dRays);
    cudaFree(dOut);
    return out;
}

}  // namespace

std::vector<float> deviceTransmittance(const FieldLeaf& field, const SceneView& view,
                                       const std::vector<Ray>& rays, Attenuation a)
{
    return run(field, view, rays, a);
}

}  // namespace vdbm::test
