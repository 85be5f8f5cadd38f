// Scene files (JSON) into plain render structs. Every error names the file and the key path:
//   scene.json: lights[1].intensity: expected a number
#pragma once

#include "cli/image_io.h"
#include "cli/work_estimate.h"

#include "density/field.h"
#include "march/render.h"
#include "mesh/mesh.h"
#include "volume/volume.h"

#include <nlohmann/json_fwd.hpp>

#include <optional>
#include <stdexcept>
#include <string>

namespace vdbm {

/// A scene file that cannot be used; what() is "<file>: <key path>: <reason>".
class SceneError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

/// The EXR layers beside RGBA that `--aov` asks for (cli/layers.h).
struct LayerRequest {
    bool transmittance = false, depth = false, lights = false, direct = false, indirect = false,
         albedo = false;
    bool all = false;  ///< asked for as "all": direct and indirect only where they exist
    bool any() const { return transmittance || depth || lights || direct || indirect || albedo; }
};

struct Scene {
    RenderJob job;
    std::vector<std::string> lightNames;  ///< one per job.lights: "name", else light0, light1, ...
    DensitySpec density;
    std::shared_ptr<LoadedGrid> grid;  ///< the grid a "grid" density loaded, if any
    float exposure = 0.0f;             ///< stops applied to the PNG preview
    float stepVoxels = 0.0f;           ///< primary step in voxels (0: not given in voxels)
    float shadowStepVoxels = 0.0f;
    /// The roulettes the scene or the command line gave; where neither did, settleRoulette
    /// takes the defaults.
    std::optional<float> roulette, shadowRoulette;
    std::shared_ptr<MeshBvh> mesh;  ///< the "bounds" mesh's BVH, if any
    MeshReport meshReport;
    std::vector<std::string> warnings;  ///< from loading the grid or the mesh
    std::string transportWhy;           ///< --transport auto: what was chosen, and why
    double passNoise = -1.0;            ///< a progressive render's last noise estimate
    WorkEstimate work;                  ///< the job's cost, estimated once it is prepared
    LayerRequest layerRequest;          ///< --aov: the layers asked for, checked against the job
    std::vector<ExrChannel> layers;     ///< --aov: the EXR's channels beside RGBA
    double layerSeconds = 0.0;          ///< --aov: the layers' render time
    CudaUpload upload;                  ///< the scene on the CUDA device, uploaded ahead
};

/// How grids named by a scene are read.
struct SceneOptions {
    LoadOptions grid;       ///< NaN policy (the grid name comes from the scene)
    bool skipEmpty = true;  ///< empty-space skipping on grid densities
    int frame = -1;         ///< >= 0: the frame number put into a grid file's pattern (%04d)
};

/// Whether `path` holds a frame number pattern: one printf-style %d or %0Nd.
bool hasFramePattern(const std::string& path);

/// `pattern` with its frame number pattern replaced by `frame` (%04d and 7: 0007); `pattern`
/// itself where it has none. Throws std::invalid_argument naming it where it has two or more.
std::string withFrame(const std::string& pattern, int frame);

/// Reads and validates a scene file. Grid files are found relative to the scene's folder.
Scene loadScene(const std::string& path, const SceneOptions& options = {});

/// Parses a scene from JSON text; `name` is used in error messages and gives the folder that
/// grid paths are relative to.
Scene parseScene(const std::string& text, const std::string& name,
                 const SceneOptions& options = {});

/// A scene for a bare grid file: a camera framing its bounding box, a sun, a scattering medium
/// scaled to the grid's size and densities.
Scene sceneForGrid(const std::string& path, const std::string& gridName,
                   const SceneOptions& options = {});

/// Makes `grid` the scene's density: a grid density with the scene's grid scale and skipping,
/// if it had one, and its bounding mesh and steps given in voxels.
void useGrid(Scene& scene, std::shared_ptr<LoadedGrid> grid);

/// Turns steps given in voxels into world units (needs a grid density).
void applyVoxelSteps(Scene& scene);

/// The roulettes of the march (MarchSettings::roulette, shadowRoulette): those given, else
/// kDefaultRoulette and kDefaultShadowRoulette where the estimator and transport play them
/// (march and adaptive; single, or octaves for the shadow roulette alone), 0 where they do
/// not. Called once they are known.
void settleRoulette(Scene& scene);

/// The roulettes a render plays unless told otherwise: unbiased, and they end rays in opaque
/// media after a few steps (docs/results/cpu-vs-vdb_render.md measures the trade).
constexpr float kDefaultRoulette = 0.1f;
constexpr float kDefaultShadowRoulette = 0.1f;

/// Attenuation variant from its name (incremental, powf, pow, optical-depth); throws
/// std::invalid_argument naming the choices.
Attenuation attenuationFromName(const std::string& name);

/// march, adaptive, ratio, delta; throws std::invalid_argument naming the choices.
Estimator estimatorFromName(const std::string& name);

}  // namespace vdbm
