#include "bench/bvh_gpu.h"

#include <cuda_runtime.h>

namespace vdbm {

namespace {

__global__ void firstHits(const MeshBoundsView mesh, const Ray* rays, int n, float* t,
                          unsigned long long* hits)
{
    const int i = blockIdx.x * blockDim.x + threadIdx.x;
    if (i >= n) return;
    MeshHit h;
    const bool hit = mesh.nextHit(ShearedRay(rays[i]), 0.0f, 0xffffffffu, kInf, h);
    t[i] = hit ? h.t : kInf;
    if (hit) atomicAdd(hits, 1ull);
}

template <class T>
T* upload(const T* data, size_t n)
{
    T* p = nullptr;
    if (cudaMalloc(&p, n * sizeof(T)) != cudaSuccess) return nullptr;
    cudaMemcpy(p, data, n * sizeof(T), cudaMemcpyHostToDevice);
    return p;
}

}  // namespace

GpuBvhTiming gpuFirstHits(const MeshBoundsView& host, const std::vector<Ray>& rays)
{
    GpuBvhTiming r;
    int count = 0;
    if (cudaGetDeviceCount(&count) != cudaSuccess || count == 0) {
        cudaGetLastError();
        r.why = "no CUDA device";
        return r;
    }
    MeshBoundsView dev = host;
    dev.nodes = upload(host.nodes, host.nodeCount);
    dev.verts = upload(host.verts, 9 * size_t(host.triCount));
    dev.triIds = upload(host.triIds, host.triCount);
    Ray* dRays = upload(rays.data(), rays.size());
    float* dT = nullptr;
    unsigned long long* dHits = nullptr;
    cudaMalloc(&dT, rays.size() * sizeof(float));
    cudaMalloc(&dHits, sizeof(unsigned long long));
    if (!dev.nodes || !dev.verts || !dev.triIds || !dRays || !dT || !dHits) {
        r.why = "device allocation failed";
    } else {
        cudaEvent_t a, b;
        cudaEventCreate(&a);
        cudaEventCreate(&b);
        const int n = int(rays.size()), block = 128;
        r.seconds = 1e30;
        for (int rep = 0; rep < 3; ++rep) {
            cudaMemset(dHits, 0, sizeof(unsigned long long));
            cudaEventRecord(a);
            firstHits<<<(n + block - 1) / block, block>>>(dev, dRays, n, dT, dHits);
            cudaEventRecord(b);
            cudaEventSynchronize(b);
            float ms = 0.0f;
            cudaEventElapsedTime(&ms, a, b);
            r.seconds = std::min(r.seconds, double(ms) * 1e-3);
        }
        const cudaError_t err = cudaGetLastError();
        if (err != cudaSuccess) {
            r.why = cudaGetErrorString(err);
        } else {
            r.ran = true;
            cudaMemcpy(&r.hits, dHits, sizeof r.hits, cudaMemcpyDeviceToHost);
            r.t.resize(rays.size());
            cudaMemcpy(r.t.data(), dT, rays.size() * sizeof(float), cudaMemcpyDeviceToHost);
        }
        cudaEventDestroy(a);
        cudaEventDestroy(b);
    }
    cudaFree(const_cast<BvhNode*>(dev.nodes));
    cudaFree(const_cast<float*>(dev.verts));
    cudaFree(const_cast<uint32_t*>(dev.triIds));
    cudaFree(dRays);
    cudaFree(dT);
    cudaFree(dHits);
    return r;
}

}  // namespace vdbm
