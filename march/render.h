// Rendering a scene on a backend. The CPU backend is a tbb::parallel_for over image tiles that
// calls the same per-pixel function (integrator.h) as the CUDA kernel.
#pragma once

#include "density/field.h"
#include "march/pixel.h"

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace vdbm {

/// What an emitter's f(x) reads, on the host: a procedural field, or a grid (host pointers;
/// `owner` keeps its buffer alive).
struct EmissionSource {
    FieldLeaf field;
    bool hasGrid = false;
    GridField grid;
    std::shared_ptr<const void> owner;

    EmissionSource() = default;
    EmissionSource(const FieldLeaf& f) : field(f) {}  // NOLINT: a field is a source
    EmissionSource(const GridField& g, std::shared_ptr<const void> gridOwner)
        : hasGrid(true), grid(g), owner(std::move(gridOwner))
    {
    }
    /// The largest value f takes.
    float largest() const { return hasGrid ? grid.maxValue : field.maxDensity(); }
};

/// Where an emitting medium's radiance varies, on the host (its view: Emitter, integrator.h):
/// the map, the source of f and, for temperatures, the blackbody table.
struct EmitterSpec {
    EmissionMap map = EmissionMap::Uniform;
    EmissionSource source;
    float scale = 1.0f, offset = 0.0f;      ///< temperature: offset + scale * f(x), kelvin
    std::vector<BlackbodyEntry> blackbody;  ///< temperature: blackbodyTable up to `hottest`
    float hottest = 0.0f;                   ///< temperature: offset + scale * source.largest()
};

/// An emission field: L_e(x) = Medium::emission * f(x).
EmitterSpec fieldEmitter(EmissionSource source);

/// A temperature field, T(x) = offset + scale * f(x) kelvin (scale > 0), and the blackbody
/// table up to its hottest temperature, where the radiance is Medium::emission (luminance 1
/// times the emission's intensity). Throws std::invalid_argument where the hottest temperature
/// is not between 500 K and 1e5 K.
EmitterSpec temperatureEmitter(EmissionSource source, float scale, float offset);

/// The environment on the host (its view: Environment, environment.h): the sky's colours, or
/// a lat-long map's texels and sampling tables.
struct EnvironmentSpec {
    EnvironmentType type = EnvironmentType::None;
    Vec3 color{0.0f};              ///< constant: the radiance; gradient: at the zenith
    Vec3 horizon{0.0f};            ///< gradient: at and below the horizon
    float rotationDegrees = 0.0f;  ///< map: turned about +y
    int width = 0, height = 0;     ///< map
    std::vector<Vec3> texels;      ///< map: rows top to bottom, times the intensity
    std::vector<float> rowCdf, columnCdf;
    int samples = 1;  ///< directions per lit sample (single scattering and octaves)

    bool any() const { return type != EnvironmentType::None; }
};

/// Radiance `color` from every direction (none where it is 0).
EnvironmentSpec constantEnvironment(Vec3 color);

/// A sky of radiance `zenith` straight up, fading linearly in the direction's height to
/// `horizon` at the horizon, and `horizon` below it.
EnvironmentSpec gradientEnvironment(Vec3 zenith, Vec3 horizon);

/// A lat-long map of width x height texels (width = 2 height; rows top to bottom, OpenEXR's
/// convention: EnvironmentMap) times `intensity`, turned by `rotationDegrees` about +y, with
/// its sampling tables. Throws std::invalid_argument for another shape, or a texel that is
/// negative or not finite (naming it).
EnvironmentSpec mapEnvironment(std::vector<Vec3> texels, int width, int height, float intensity,
                               float rotationDegrees);

/// A rectangle of a frame's pixels: its top-left pixel and its size.
struct PixelWindow {
    int x = 0, y = 0, width = 0, height = 0;
};

/// A render request, on the host.
struct RenderJob {
    Camera camera;
    Medium medium;
    EmitterSpec emitter;  ///< where the medium's emission varies (uniform unless set)
    std::vector<Light> lights;
    EnvironmentSpec environment;
    MarchSettings march;
    int width = 640, height = 360;
    /// The pixels to render (a tile of the frame, as MPI ranks render them; width 0: all of
    /// it). Each pixel is the one a render of the whole frame gives, bit for bit.
    PixelWindow window;
    PixelWindow region() const
    {
        return window.width > 0 ? window : PixelWindow{0, 0, width, height};
    }
    /// CUDA, `per-step` shadow strategy: lanes per pixel, 4 or 8.
    int stepLanes = 8;

    /// What a lit sample gathers light from (SceneView::sources): the lights, and the
    /// environment's directions where single scattering or the octaves see it.
    int sources() const { return int(lights.size()) + environmentSamples(); }
    /// The environment's directions per lit sample. The path transport reaches constant and
    /// gradient skies by escaping paths alone (sampling the phase function is what it would
    /// do), a map both ways (Environment::withEscapes).
    int environmentSamples() const
    {
        if (!environment.any()) return 0;
        if (march.transport != Transport::Path) return environment.samples;
        return environment.type == EnvironmentType::Map ? environment.samples : 0;
    }
};

/// RGBA float framebuffer, rows top to bottom.
struct Image {
    int width = 0, height = 0;
    std::vector<float> rgba;
};

struct RenderStats {
    std::string backend;
    std::string device;
    uint64_t densitySamples = 0;  ///< primary + shadow
    uint64_t shadowSamples = 0;
    double seconds = 0.0;        ///< rendering (CUDA: kernels and the copy back)
    double setupSeconds = 0.0;   ///< CUDA: the render's own allocation and upload
    double uploadSeconds = 0.0;  ///< CUDA: the scene's upload, at the render or ahead of it
    bool uploadedAhead = false;  ///< CUDA: the scene was uploaded before the render (uploadCuda)
    double kernelSeconds = 0.0;  ///< CUDA: the kernels alone (events around them)
    double launchSeconds = 0.0;  ///< CUDA: the host's time issuing the launches
    double copySeconds = 0.0;    ///< CUDA: the frame's copy back, after the kernels ended
    uint64_t deviceBytes = 0;    ///< CUDA: device memory allocated for the scene, frame, counters
    // CUDA: what the compiler and the occupancy calculator say of the kernel that ran.
    int registers = 0;       ///< registers per thread
    int localBytes = 0;      ///< local memory (spills) per thread
    double occupancy = 0.0;  ///< resident warps per SM / the SM's maximum
};

/// Called with the finished fraction in [0, 1]; from one thread at a time.
using ProgressFn = std::function<void(double)>;

/// Throws std::invalid_argument when the job cannot be rendered (size, steps, spp, lights).
void validateJob(const RenderJob& job);

/// The flat view the integrator reads; `lights` and the job must outlive it (its emitter and
/// environment point into job.emitter and job.environment).
SceneView makeSceneView(const RenderJob& job, const Light* lights);

/// How the CUDA backend spreads a pixel's shadow rays: `inline`, one thread marches the primary
/// ray and every light's shadow rays; `per-light`, a group of lanes of a warp walks the same
/// primary ray and each lane marches the shadow rays of its own lights, a warp shuffle adding
/// their contributions per step; `per-step`, a group of RenderJob::stepLanes lanes walks the
/// same primary ray and deals its lit steps out among them, lane k taking the steps k, k + G,
/// ..., so that G steps' shadow rays (toward every light) march at once, and the lanes'
/// radiance is added at the ray's end; `auto`, per-step or per-light for images with fewer
/// pixels than the device holds threads, as planShadows says, else inline. Per-light and
/// per-step are built for the march estimator; the others run inline.
enum class ShadowStrategy : uint8_t { Inline, PerLight, PerStep, Auto };
inline constexpr EnumName<ShadowStrategy> kShadowStrategyNames[] = {
    {"auto", ShadowStrategy::Auto},
    {"inline", ShadowStrategy::Inline},
    {"per-light", ShadowStrategy::PerLight},
    {"per-step", ShadowStrategy::PerStep}};

/// The strategy's name as the command line spells it (`per-light`, ...).
inline const char* strategyName(ShadowStrategy strategy)
{
    return nameIn(kShadowStrategyNames, strategy);
}

/// Lanes per pixel for the per-light strategy: the smallest of 2, 4, 8, 32 that holds every
/// light (RenderJob::sources: environment directions count; 1 for one or none).
inline int perLightLanes(int lights)
{
    if (lights <= 1) return 1;
    if (lights <= 2) return 2;
    if (lights <= 4) return 4;
    if (lights <= 8) return 8;
    return 32;
}

/// What the CUDA backend runs for a job and the strategy asked for: `strategy` as it resolves
/// (auto to per-step, per-light or inline; per-light and per-step to inline for the other
/// estimators, and per-step to inline without lights), `lanes` per pixel (the kernel's group
/// size G: 1 inline, perLightLanes for per-light, RenderJob::stepLanes for per-step) and,
/// where a strategy asked for by name could not run, `fallback` saying why. Decided here once,
/// for renderCuda and for the benchmark.
struct ShadowPlan {
    ShadowStrategy strategy = ShadowStrategy::Inline;
    int lanes = 1;
    const char* fallback = nullptr;
};
/// Auto (docs/design.md, "Decisions"), where the pixels alone would leave the device idle (no
/// more than 2048 per SM of `multiprocessors`) and the march estimator runs: per-step
/// (RenderJob::stepLanes) for a grid with at least 1000 primary and 100 shadow steps, else
/// per-light with 4 or more lights, else inline.
ShadowPlan planShadows(const DensitySpec& density, const RenderJob& job, ShadowStrategy asked,
                       int multiprocessors);

/// Whether a CUDA device can be used, its name, or why not. Never throws.
struct CudaDevice {
    bool available = false;
    std::string name;    ///< e.g. "NVIDIA H100 80GB HBM3"
    std::string reason;  ///< why not, when unavailable
    int multiprocessors = 0;
};
CudaDevice probeCuda();

/// Free and total memory of the device the CUDA backend renders on, in bytes (0 and 0 where
/// there is none). Creates the device's context.
struct CudaMemory {
    uint64_t freeBytes = 0, totalBytes = 0;
};
CudaMemory cudaMemory();

/// Makes the CUDA backend render on device `ordinal` modulo the devices there are (MPI ranks
/// pick theirs by their rank on the node); probeCuda then reports that device. Returns the
/// device chosen, -1 where there is none. Without a call, device 0.
int selectCudaDevice(int ordinal);

/// Device-to-device copy bandwidth of the first CUDA device in GB/s (bytes read + written over
/// time), measured with a 1 GiB buffer; 0 when no device is available.
double measureCudaBandwidth();

/// Copies `count` floats from `src` to `dst` with every core (TBB): the CUDA backend's step from
/// its page-locked stage into an Image.
void copyWithAllCores(float* dst, const float* src, size_t count);

/// A scene in device memory ahead of its renders (uploadCuda). Opaque outside the CUDA backend.
class DeviceScene;
struct CudaUpload {
    std::shared_ptr<const DeviceScene> scene;  ///< none: nothing was uploaded
    uint64_t bytes = 0;                        ///< device memory it holds
    double seconds = 0.0;                      ///< its allocation and upload
};

/// Uploads what renderCuda reads of `density` and `job` on the device (the grids and their
/// tables, a bounding mesh's BVH, the lights, the emitter's field and table, the environment
/// map), on a stream of its own that neither waits for a render in flight nor holds it up: a
/// sequence uploads the next frame while the current one renders, and a render in passes
/// uploads once for all of them. Throws std::runtime_error as renderCuda does.
CudaUpload uploadCuda(const DensitySpec& density, const RenderJob& job);

/// Renders on the selected CUDA device; throws std::runtime_error naming the CUDA call and the
/// error when anything fails (no device, out of memory, a failed launch). With `uploaded` (made
/// by uploadCuda of the same density and a job with the same lights, emitter and environment)
/// the render reads it rather than uploading the scene itself.
RenderStats renderCuda(const DensitySpec& density, const RenderJob& job, Image& image,
                       ShadowStrategy strategy = ShadowStrategy::Auto,
                       const ProgressFn& progress = {}, const CudaUpload* uploaded = nullptr);

/// Renders on the CPU with `threads` TBB threads (0: all cores).
RenderStats renderCpu(const DensitySpec& density, const RenderJob& job, Image& image,
                      const ProgressFn& progress = {}, int threads = 0);

}  // namespace vdbm
