// The `vdbmarch` Python module: the renderer driven from Python with the CLI's scene format,
// validation and messages (cli/run.h), images as numpy arrays.
#include "cli/image_io.h"
#include "cli/run.h"
#include "cli/scene.h"
#include "volume/volume.h"

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <string>

namespace py = pybind11;
using namespace vdbm;

namespace {

/// A loaded grid, held by Python: rendered as a scene's density without reading its file again.
struct Grid {
    std::shared_ptr<LoadedGrid> grid;
};

/// Thrown out of a render's progress callback when Python has a pending exception (Ctrl-C, or
/// the user's callback raised): the render stops, and the exception is raised once the GIL is
/// back.
struct Interrupted {};

py::dict infoDict(const GridInfo& g)
{
    py::dict d;
    d["name"] = g.name;
    d["type"] = g.type;
    d["class"] = g.gridClass;
    d["voxel_size"] = py::make_tuple(g.voxelSize[0], g.voxelSize[1], g.voxelSize[2]);
    d["active_voxels"] = g.activeVoxels;
    d["bbox_index"] = py::make_tuple(py::make_tuple(g.indexMin[0], g.indexMin[1], g.indexMin[2]),
                                     py::make_tuple(g.indexMax[0], g.indexMax[1], g.indexMax[2]));
    d["bbox_world"] = py::make_tuple(py::make_tuple(g.worldMin[0], g.worldMin[1], g.worldMin[2]),
                                     py::make_tuple(g.worldMax[0], g.worldMax[1], g.worldMax[2]));
    d["value_range"] = py::make_tuple(g.minValue, g.maxValue);
    d["memory_bytes"] = g.memoryBytes;
    return d;
}

/// "WxH" or (W, H).
std::string resolutionText(const py::handle& v)
{
    if (py::isinstance<py::str>(v)) return v.cast<std::string>();
    const auto wh = v.cast<std::pair<int, int>>();
    return std::to_string(wh.first) + "x" + std::to_string(wh.second);
}

/// The keyword arguments as the command line's options (RenderOptions); unknown names raise.
RenderOptions optionsFrom(const py::kwargs& kw, py::object& progress,
                          std::shared_ptr<Grid>& density)
{
    RenderOptions o;
    o.quiet = true;
    for (const auto& item : kw) {
        const std::string key = item.first.cast<std::string>();
        const py::handle v = item.second;
        if (key == "resolution")
            o.resolution = resolutionText(v);
        else if (key == "steps")
            o.steps = v.cast<int>();
        else if (key == "shadow_steps")
            o.shadowSteps = v.cast<int>();
        else if (key == "spp")
            o.spp = v.cast<int>();
        else if (key == "seed")
            o.seed = v.cast<int>();
        else if (key == "bounces")
            o.bounces = v.cast<int>();
        else if (key == "env_samples")
            o.envSamples = v.cast<int>();
        else if (key == "fov")
            o.fov = v.cast<float>();
        else if (key == "cutoff")
            o.cutoff = v.cast<float>();
        else if (key == "roulette")
            o.roulette = v.cast<float>();
        else if (key == "shadow_roulette")
            o.shadowRoulette = v.cast<float>();
        else if (key == "min_density")
            o.minDensity = v.cast<float>();
        else if (key == "step_depth")
            o.stepDepth = v.cast<float>();
        else if (key == "estimator")
            o.estimator = v.cast<std::string>();
        else if (key == "attenuation")
            o.attenuation = v.cast<std::string>();
        else if (key == "transport")
            o.transport = v.cast<std::string>();
        else if (key == "ms_approx")
            o.msApprox = v.cast<std::string>();
        else if (key == "aov") {
            // A list of layer names, or the command line's comma-separated string.
            if (py::isinstance<py::str>(v)) {
                o.aov = v.cast<std::string>();
            } else {
                for (const std::string& name : v.cast<std::vector<std::string>>())
                    o.aov += (o.aov.empty() ? "" : ",") + name;
            }
        } else if (key == "env")
            o.environment = py::str(v).cast<std::string>();
        else if (key == "backend")
            o.backend = v.cast<std::string>();
        else if (key == "threads")
            o.threads = v.cast<int>();
        else if (key == "jitter")
            o.jitter = v.cast<bool>();
        else if (key == "grid")
            o.gridName = v.cast<std::string>();
        else if (key == "progress")
            progress = py::reinterpret_borrow<py::object>(v);
        else if (key == "density")
            density = v.cast<std::shared_ptr<Grid>>();
        else
            throw py::type_error("render() got an unexpected keyword argument '" + key + "'");
    }
    if (o.backend != "auto" && o.backend != "cpu" && o.backend != "cuda")
        throw py::value_error("backend must be 'auto', 'cpu' or 'cuda', got '" + o.backend + "'");
    return o;
}

/// The scene argument: a path (scene file or grid), or a dict in the scene format (paths in it
/// relative to the working directory; messages name it "<dict>").
Scene sceneFrom(const py::object& scene, RenderOptions& o)
{
    if (py::isinstance<py::dict>(scene)) {
        const std::string text =
            py::module_::import("json").attr("dumps")(scene).cast<std::string>();
        o.input = "<dict>";
        return parseScene(text, o.input, sceneOptionsFor(o));
    }
    o.input = py::str(py::module_::import("os").attr("fspath")(scene)).cast<std::string>();
    return loadInput(o);
}

py::array_t<float> imageArray(Image&& image)
{
    auto* held = new std::vector<float>(std::move(image.rgba));
    py::capsule owner(held, [](void* p) { delete static_cast<std::vector<float>*>(p); });
    return py::array_t<float>(
        {image.height, image.width, 4},
        {sizeof(float) * 4 * size_t(image.width), sizeof(float) * 4, sizeof(float)}, held->data(),
        owner);
}

py::tuple render(const py::object& scene, const py::kwargs& kw)
{
    py::object progress = py::none();
    std::shared_ptr<Grid> density;
    RenderOptions o = optionsFrom(kw, progress, density);
    Scene s = sceneFrom(scene, o);
    if (density) useGrid(s, density->grid);
    prepareScene(o, s);
    Image image;
    RenderStats stats;
    bool interrupted = false;
    {
        py::gil_scoped_release release;
        // Called between tiles (CPU) or bands (CUDA), one thread at a time: a pending
        // exception stops the render. Tiles finish out of order: the fraction never goes back.
        double reported = 0.0;
        const ProgressFn report = [&](double fraction) {
            py::gil_scoped_acquire acquire;
            if (PyErr_CheckSignals() != 0) throw Interrupted{};
            reported = std::max(reported, fraction);
            if (!progress.is_none()) {
                try {
                    progress(reported);
                } catch (py::error_already_set& e) {
                    e.restore();
                    throw Interrupted{};
                }
            }
        };
        try {
            stats = renderScene(o, s, image, report);
        } catch (const Interrupted&) {
            interrupted = true;
        }
    }
    if (interrupted) throw py::error_already_set();
    py::object statsDict =
        py::module_::import("json").attr("loads")(statsJson(stats, s, RunTimes{}));
    if (!s.layers.empty()) {
        // The EXR's channels beside RGBA, by name, as H x W arrays.
        py::dict channels;
        for (ExrChannel& c : s.layers) {
            auto* held = new std::vector<float>(std::move(c.values));
            py::capsule owner(held, [](void* p) { delete static_cast<std::vector<float>*>(p); });
            channels[py::str(c.name)] = py::array_t<float>(
                {image.height, image.width}, {sizeof(float) * size_t(image.width), sizeof(float)},
                held->data(), owner);
        }
        statsDict["channels"] = channels;
    }
    return py::make_tuple(imageArray(std::move(image)), statsDict);
}

std::shared_ptr<Grid> gridFromArray(
    const py::array_t<float, py::array::c_style | py::array::forcecast>& a, double voxelSize,
    const std::tuple<double, double, double>& origin)
{
    if (a.ndim() != 3) throw py::value_error("expected a 3-D array of densities (x, y, z)");
    const double o[3] = {std::get<0>(origin), std::get<1>(origin), std::get<2>(origin)};
    auto g = std::make_shared<Grid>();
    const int n[3] = {int(a.shape(0)), int(a.shape(1)), int(a.shape(2))};
    const float* values = a.data();
    {
        py::gil_scoped_release release;
        g->grid = gridFromDense(values, n, voxelSize, o);
    }
    return g;
}

}  // namespace

PYBIND11_MODULE(vdbmarch, m)
{
    m.doc() = "vdbmarch: a volumetric renderer for OpenVDB/NanoVDB grids and procedural media";
    static py::exception<SceneError> sceneError(m, "SceneError", PyExc_ValueError);
    static py::exception<VolumeError> volumeError(m, "VolumeError", PyExc_ValueError);
    py::register_exception_translator([](std::exception_ptr p) {
        try {
            if (p) std::rethrow_exception(p);
        } catch (const SceneError& e) {
            sceneError(e.what());
        } catch (const VolumeError& e) {
            volumeError(e.what());
        } catch (const ImageError& e) {
            PyErr_SetString(PyExc_ValueError, e.what());
        }
    });

    py::class_<Grid, std::shared_ptr<Grid>>(m, "Grid",
                                            "A float grid loaded once, rendered as a density "
                                            "(render(scene, density=grid)).")
        .def_property_readonly("info", [](const Grid& g) { return infoDict(g.grid->info); })
        .def_property_readonly("warnings", [](const Grid& g) { return g.grid->warnings; })
        .def("__repr__", [](const Grid& g) {
            return "<vdbmarch.Grid '" + g.grid->info.name + "', " +
                   std::to_string(g.grid->info.activeVoxels) + " active voxels>";
        });

    m.def("render", &render, py::arg("scene"),
          "render(scene, **overrides) -> (image, stats)\n\n"
          "scene: a scene file or grid path, or a dict in the scene format. The overrides are "
          "the command line's options by their Python names (resolution=(W, H) or 'WxH', spp, "
          "steps, shadow_steps, estimator, transport, bounces, env, env_samples, seed, fov, "
          "backend='auto'|'cpu'|'cuda', threads, ...), plus density=Grid (render that grid as "
          "the scene's density), aov=['T', 'depth', 'lights', ...] (the EXR layers of --aov) "
          "and progress=callable(fraction). Returns a float32 array of height x width x RGBA "
          "and the stats dict of --stats-json; with aov, stats['channels'] holds each layer's "
          "channels by name ('T.R', 'depth.Z', 'light.key.R', ...) as height x width arrays.");
    m.def(
        "load_grid",
        [](const std::string& path, const std::string& name) {
            LoadOptions lo;
            lo.gridName = name;
            auto g = std::make_shared<Grid>();
            py::gil_scoped_release release;
            g->grid = loadGrid(path, lo);
            return g;
        },
        py::arg("path"), py::arg("name") = "",
        "load_grid(path, name='') -> Grid: a float grid of a .vdb or .nvdb file (the first "
        "float grid where no name is given).");
    m.def(
        "info",
        [](const std::string& path) {
            py::list grids;
            for (const GridInfo& g : describeFile(path)) grids.append(infoDict(g));
            return grids;
        },
        py::arg("path"), "info(path) -> [dict]: every grid of a .vdb or .nvdb file.");
    m.def("grid_from_array", &gridFromArray, py::arg("array"), py::arg("voxel_size") = 1.0,
          py::arg("origin") = std::make_tuple(0.0, 0.0, 0.0),
          "grid_from_array(array, voxel_size=1.0, origin=(0, 0, 0)) -> Grid: a 3-D float32 "
          "array indexed [x, y, z] as a density grid; voxel (0, 0, 0) is centred on origin.");
    m.def(
        "read_exr", [](const std::string& path) { return imageArray(readExr(path)); },
        py::arg("path"), "read_exr(path) -> float32 array of height x width x RGBA.");
    const auto imageFrom =
        [](const py::array_t<float, py::array::c_style | py::array::forcecast>& a) {
            if (a.ndim() != 3 || a.shape(2) != 4)
                throw py::value_error("expected a height x width x 4 float array");
            Image image;
            image.height = int(a.shape(0));
            image.width = int(a.shape(1));
            image.rgba.assign(a.data(), a.data() + a.size());
            return image;
        };
    m.def(
        "write_exr",
        [imageFrom](const std::string& path,
                    const py::array_t<float, py::array::c_style | py::array::forcecast>& a) {
            writeExr(path, imageFrom(a));
        },
        py::arg("path"), py::arg("image"), "write_exr(path, image): an RGBA float EXR.");
    m.def(
        "write_png",
        [imageFrom](const std::string& path,
                    const py::array_t<float, py::array::c_style | py::array::forcecast>& a,
                    float exposure) { writePng(path, imageFrom(a), exposure); },
        py::arg("path"), py::arg("image"), py::arg("exposure") = 0.0f,
        "write_png(path, image, exposure=0): the sRGB PNG preview of a linear RGBA image, "
        "as render --png writes it (exposure in stops).");
}
