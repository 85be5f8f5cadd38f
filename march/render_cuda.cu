// The CUDA backend: device probing, the frame's set-up (device_scene.h), the launches of the
// kernels the scene needs (render_launch.h) and the copy back.
#include "core/cuda_check.h"
#include "march/device_scene.h"
#include "march/frame_stage.h"
#include "march/render_launch.h"

#include <cuda_runtime.h>

#include <chrono>
#include <memory>
#include <stdexcept>
#include <string>

namespace vdbm {

KernelInfo queryKernel(const void* kernel)
{
    cudaFuncAttributes attr{};
    VDBM_CUDA_CHECK(cudaFuncGetAttributes(&attr, kernel));
    int blocks = 0, device = 0, maxThreads = 0;
    VDBM_CUDA_CHECK(
        cudaOccupancyMaxActiveBlocksPerMultiprocessor(&blocks, kernel, kRenderBlock, 0));
    VDBM_CUDA_CHECK(cudaGetDevice(&device));
    VDBM_CUDA_CHECK(
        cudaDeviceGetAttribute(&maxThreads, cudaDevAttrMaxThreadsPerMultiProcessor, device));
    KernelInfo k;
    k.registers = attr.numRegs;
    k.localBytes = int(attr.localSizeBytes);
    k.occupancy = maxThreads > 0 ? double(blocks * kRenderBlock) / maxThreads : 0.0;
    return k;
}

namespace {

/// A pair of events around the render's kernels.
struct KernelTimer {
    cudaEvent_t start = nullptr, stop = nullptr;
    KernelTimer()
    {
        VDBM_CUDA_CHECK(cudaEventCreate(&start));
        VDBM_CUDA_CHECK(cudaEventCreate(&stop));
    }
    ~KernelTimer()
    {
        cudaEventDestroy(start);
        cudaEventDestroy(stop);
    }
    double seconds() const
    {
        float ms = 0.0f;
        VDBM_CUDA_CHECK(cudaEventElapsedTime(&ms, start, stop));
        return 1e-3 * double(ms);
    }
    KernelTimer(const KernelTimer&) = delete;
    KernelTimer& operator=(const KernelTimer&) = delete;
};

}  // namespace

namespace {
int gDevice = 0;  // selectCudaDevice's choice
}  // namespace

double measureCudaBandwidth()
{
    if (!probeCuda().available) return 0.0;
    VDBM_CUDA_CHECK(cudaSetDevice(gDevice));
    const size_t bytes = size_t(1) << 30;
    DeviceArray<char> a(bytes, "the bandwidth test"), b(bytes, "the bandwidth test");
    VDBM_CUDA_CHECK(cudaMemset(a.get(), 1, bytes));
    VDBM_CUDA_CHECK(cudaMemcpy(b.get(), a.get(), bytes, cudaMemcpyDeviceToDevice));  // warm-up
    cudaEvent_t start, stop;
    VDBM_CUDA_CHECK(cudaEventCreate(&start));
    VDBM_CUDA_CHECK(cudaEventCreate(&stop));
    const int reps = 10;
    VDBM_CUDA_CHECK(cudaEventRecord(start));
    for (int i = 0; i < reps; ++i)
        VDBM_CUDA_CHECK(cudaMemcpy(b.get(), a.get(), bytes, cudaMemcpyDeviceToDevice));
    VDBM_CUDA_CHECK(cudaEventRecord(stop));
    VDBM_CUDA_CHECK(cudaEventSynchronize(stop));
    float ms = 0.0f;
    VDBM_CUDA_CHECK(cudaEventElapsedTime(&ms, start, stop));
    cudaEventDestroy(start);
    cudaEventDestroy(stop);
    return 2.0 * double(bytes) * reps / (double(ms) * 1e-3) / 1e9;
}

int selectCudaDevice(int ordinal)
{
    int count = 0;
    if (cudaGetDeviceCount(&count) != cudaSuccess || count == 0) {
        cudaGetLastError();
        return -1;
    }
    gDevice = ((ordinal % count) + count) % count;
    return gDevice;
}

CudaDevice probeCuda()
{
    CudaDevice d;
    int count = 0;
    const cudaError_t err = cudaGetDeviceCount(&count);
    if (err != cudaSuccess) {
        cudaGetLastError();
        d.reason = err == cudaErrorNoDevice || err == cudaErrorInsufficientDriver
                       ? std::string("no CUDA device (no GPU or no driver on this machine)")
                       : std::string("no CUDA device (") + cudaGetErrorString(err) + ")";
        return d;
    }
    if (count == 0) {
        d.reason = "no CUDA device";
        return d;
    }
    cudaDeviceProp prop{};
    if (gDevice >= count || cudaGetDeviceProperties(&prop, gDevice) != cudaSuccess) {
        cudaGetLastError();
        d.reason = "cannot query CUDA device " + std::to_string(gDevice);
        return d;
    }
    d.available = true;
    d.name = prop.name;
    d.multiprocessors = prop.multiProcessorCount;
    return d;
}

CudaMemory cudaMemory()
{
    CudaMemory m;
    size_t freeBytes = 0, totalBytes = 0;
    if (!probeCuda().available || cudaSetDevice(gDevice) != cudaSuccess ||
        cudaMemGetInfo(&freeBytes, &totalBytes) != cudaSuccess) {
        cudaGetLastError();
        return m;
    }
    m.freeBytes = freeBytes;
    m.totalBytes = totalBytes;
    return m;
}

namespace {

/// The device the backend renders on (selectCudaDevice's), made current; throws where there is
/// none.
CudaDevice currentDevice()
{
    const CudaDevice dev = probeCuda();
    if (!dev.available) throw std::runtime_error("CUDA backend: " + dev.reason);
    VDBM_CUDA_CHECK(cudaSetDevice(gDevice));
    return dev;
}

/// The scene uploaded to the current device, timed.
CudaUpload upload(const DensitySpec& density, const RenderJob& job)
{
    const auto start = std::chrono::steady_clock::now();
    CudaUpload u;
    u.scene = std::make_shared<const DeviceScene>(density, job);
    u.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    u.bytes = u.scene->bytes();
    return u;
}

}  // namespace

CudaUpload uploadCuda(const DensitySpec& density, const RenderJob& job)
{
    validateJob(job);
    currentDevice();
    return upload(density, job);
}

namespace {

/// Waits for the render's kernels when it ends, a throw included: the scene's memory is freed in
/// the order of its upload stream, which does not wait for them.
struct KernelsEnded {
    KernelsEnded() = default;
    ~KernelsEnded() { cudaStreamSynchronize(nullptr); }
    KernelsEnded(const KernelsEnded&) = delete;
    KernelsEnded& operator=(const KernelsEnded&) = delete;
};

}  // namespace

RenderStats renderCuda(const DensitySpec& density, const RenderJob& job, Image& image,
                       ShadowStrategy strategy, const ProgressFn& progress,
                       const CudaUpload* uploaded)
{
    validateJob(job);
    const Estimator e =
        job.march.transport == Transport::Path ? Estimator::Path : job.march.estimator;
    if (job.medium.emits() && !cudaRendersEmission(e, job.march.attenuation))
        throw std::invalid_argument(kCudaEmissionAttenuation);
    const CudaDevice dev = currentDevice();
    const auto setupStart = std::chrono::steady_clock::now();

    const bool ahead = uploaded && uploaded->scene;
    const CudaUpload own = ahead ? *uploaded : upload(density, job);
    const DeviceScene& scene = *own.scene;
    const PixelWindow window = job.region();
    const size_t pixels = size_t(window.width) * window.height;
    DeviceArray<float4> frame(pixels, "the framebuffer");
    DeviceArray<unsigned long long> counters(2, "the sample counters");
    const KernelsEnded kernelsEnded;
    VDBM_CUDA_CHECK(cudaMemsetAsync(counters.get(), 0, 2 * sizeof(unsigned long long), nullptr));
    KernelTimer timer;
    // The legacy default stream alone: an upload beside the render goes on.
    VDBM_CUDA_CHECK(cudaStreamSynchronize(nullptr));

    RenderLaunch launch;
    launch.view = makeSceneView(job, scene.lights());
    launch.view.emitter = scene.emitter(launch.view.emitter);
    launch.view.environment = scene.environment(launch.view.environment);
    launch.plan = planShadows(density, job, strategy, dev.multiprocessors);
    launch.frame = frame.get();
    launch.counters = counters.get();
    launch.progress = &progress;
    const auto start = std::chrono::steady_clock::now();
    VDBM_CUDA_CHECK(cudaEventRecord(timer.start));
    const KernelInfo info =
        dispatchField(density, scene.grid, scene.bounds,
                      [&](const auto& field) { return launchRender(field, launch); });
    const auto launched = std::chrono::steady_clock::now();
    VDBM_CUDA_CHECK(cudaEventRecord(timer.stop));
    // While the kernels run: a new Image's memory is zeroed here, not after them.
    image.width = window.width;
    image.height = window.height;
    image.rgba.resize(pixels * 4);
    VDBM_CUDA_CHECK(cudaEventSynchronize(timer.stop));
    const auto finished = std::chrono::steady_clock::now();
    copyFrameToHost(image.rgba.data(), frame.get(), pixels * sizeof(float4));
    const auto copied = std::chrono::steady_clock::now();
    unsigned long long counts[2] = {0, 0};
    VDBM_CUDA_CHECK(cudaMemcpy(counts, counters.get(), sizeof counts, cudaMemcpyDeviceToHost));
    const auto end = std::chrono::steady_clock::now();

    RenderStats stats;
    const ShadowPlan& plan = launch.plan;
    stats.backend = "cuda";
    stats.device = dev.name + (plan.lanes > 1 ? std::string(", ") + strategyName(plan.strategy) +
                                                    " " + std::to_string(plan.lanes) + " lanes"
                                              : std::string());
    if (plan.fallback)
        stats.device += std::string(", inline (") + plan.fallback + ")";
    else if (strategy == ShadowStrategy::Auto)
        stats.device += plan.lanes > 1 ? " (auto)" : ", inline (auto)";
    stats.densitySamples = counts[0] + counts[1];
    stats.shadowSamples = counts[1];
    stats.registers = info.registers;
    stats.localBytes = info.localBytes;
    stats.occupancy = info.occupancy;
    const auto seconds = [](auto from, auto to) {
        return std::chrono::duration<double>(to - from).count();
    };
    stats.seconds = seconds(start, end);
    stats.kernelSeconds = timer.seconds();
    stats.launchSeconds = seconds(start, launched);
    stats.copySeconds = seconds(finished, copied);
    stats.setupSeconds = seconds(setupStart, start);
    stats.uploadSeconds = own.seconds;
    stats.uploadedAhead = ahead;
    stats.deviceBytes = own.bytes + frame.bytes() + counters.bytes();
    return stats;
}

}  // namespace vdbm
