#include "cli/scene.h"

#include "cli/image_io.h"
#include "core/blackbody.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <memory>
#include <sstream>
#include <utility>
#include <vector>

namespace vdbm {

namespace {

using json = nlohmann::json;

/// A JSON object being read, with the key path that error messages name. Unknown keys are
/// errors: a misspelt key must not be silently ignored.
class Reader {
public:
    Reader(const json& value, std::string path, const std::string& file)
        : mValue(value), mPath(std::move(path)), mFile(file)
    {
        if (!mValue.is_object()) fail("expected an object");
    }

    [[noreturn]] void fail(const std::string& what) const { failAt(mPath, what); }
    [[noreturn]] void failAt(const std::string& path, const std::string& what) const
    {
        throw SceneError(mFile + ": " + (path.empty() ? std::string() : path + ": ") + what);
    }
    Reader sub(const json& value, const std::string& path) const
    {
        return Reader(value, path, mFile);
    }
    std::string child(const std::string& key) const
    {
        return mPath.empty() ? key : mPath + "." + key;
    }
    bool has(const char* key) const { return mValue.contains(key); }
    const json& raw(const char* key) const { return mValue.at(key); }

    void allow(std::initializer_list<const char*> keys) const
    {
        for (auto it = mValue.begin(); it != mValue.end(); ++it) {
            bool known = false;
            for (const char* k : keys) known = known || it.key() == k;
            if (!known) failAt(child(it.key()), "unknown key");
        }
    }

    double number(const char* key, double fallback, double lo, double hi) const
    {
        if (!has(key)) return fallback;
        return checkNumber(raw(key), child(key), lo, hi);
    }
    double requiredNumber(const char* key, double lo, double hi) const
    {
        if (!has(key)) fail(std::string("missing key '") + key + "'");
        return number(key, 0.0, lo, hi);
    }
    int integer(const char* key, int fallback, int lo, int hi) const
    {
        if (!has(key)) return fallback;
        const json& v = raw(key);
        if (!v.is_number_integer() && !v.is_number_unsigned())
            failAt(child(key), "expected an integer");
        const double d = v.get<double>();
        if (d < lo || d > hi)
            failAt(child(key),
                   "must be between " + std::to_string(lo) + " and " + std::to_string(hi));
        return v.get<int>();
    }
    bool boolean(const char* key, bool fallback) const
    {
        if (!has(key)) return fallback;
        if (!raw(key).is_boolean()) failAt(child(key), "expected true or false");
        return raw(key).get<bool>();
    }
    std::string string(const char* key, const std::string& fallback) const
    {
        if (!has(key)) return fallback;
        if (!raw(key).is_string()) failAt(child(key), "expected a string");
        return raw(key).get<std::string>();
    }
    /// A vector given as [x, y, z]; with `scalarOk`, a single number stands for all three.
    Vec3 vec3(const char* key, Vec3 fallback, double lo = -1e30, double hi = 1e30,
              bool scalarOk = false) const
    {
        if (!has(key)) return fallback;
        const json& v = raw(key);
        const std::string p = child(key);
        if (scalarOk && v.is_number()) return Vec3(float(checkNumber(v, p, lo, hi)));
        if (!v.is_array() || v.size() != 3)
            failAt(p, scalarOk ? "expected a number or an array of 3 numbers"
                               : "expected an array of 3 numbers");
        Vec3 out;
        for (int i = 0; i < 3; ++i)
            out[i] = float(checkNumber(v[i], p + "[" + std::to_string(i) + "]", lo, hi));
        return out;
    }
    Vec3 requiredVec3(const char* key) const
    {
        if (!has(key)) fail(std::string("missing key '") + key + "'");
        return vec3(key, Vec3());
    }
    template <class T, size_t N>
    T choice(const char* key, const std::string& fallback, const EnumName<T> (&names)[N]) const
    {
        const std::string name = string(key, fallback);
        T value{};
        if (valueIn(names, name, value)) return value;
        failAt(child(key), "'" + name + "' is not one of: " + listOf(names));
    }

private:
    double checkNumber(const json& v, const std::string& path, double lo, double hi) const
    {
        if (!v.is_number()) failAt(path, "expected a number");
        const double d = v.get<double>();
        if (!std::isfinite(d) || d < lo || d > hi) {
            std::ostringstream os;
            os << "must be between " << lo << " and " << hi;
            failAt(path, os.str());
        }
        return d;
    }

    const json& mValue;
    std::string mPath;
    const std::string& mFile;
};

Camera readCamera(const Reader& r)
{
    r.allow({"type", "position", "lookat", "up", "fov", "frame"});
    Camera c;
    c.projection = r.choice<Projection>("type", "perspective", kProjectionNames);
    c.position = r.vec3("position", c.position);
    c.lookAt = r.vec3("lookat", c.lookAt);
    c.up = r.vec3("up", c.up);
    c.fovDegrees = float(r.number("fov", c.fovDegrees, 0.01, 179.0));
    c.frameWidth = float(r.number("frame", c.frameWidth, 1e-6, 1e12));
    const Vec3 forward = c.lookAt - c.position;
    if (length(forward) == 0.0f) r.fail("position and lookat must differ");
    if (length(cross(normalize(forward), c.up)) < 1e-6f)
        r.fail("up must not be parallel to the view direction");
    return c;
}

/// A light, and its name (`fallback` where it gives none): letters, digits and underscores,
/// as an EXR layer's name takes them (light.<name>.R).
Light readLight(const Reader& r, const std::string& fallback, std::string& name)
{
    r.allow({"type", "direction", "position", "color", "intensity", "name"});
    name = r.string("name", fallback);
    if (name.empty() || name.size() > 64 ||
        name.find_first_not_of("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_") !=
            std::string::npos)
        r.failAt(r.child("name"), "a name is 1 to 64 letters, digits or underscores");
    Light l;
    l.type = r.choice<LightType>("type", "directional", kLightTypeNames);
    l.color = r.vec3("color", l.color, 0.0, 1e12, true);
    l.intensity = float(r.number("intensity", l.intensity, 0.0, 1e12));
    if (l.type == LightType::Directional) {
        if (r.has("position"))
            r.failAt(r.child("position"), "a directional light has no position (use direction)");
        const Vec3 d = r.requiredVec3("direction");
        if (length(d) == 0.0f) r.failAt(r.child("direction"), "must not be zero");
        l.direction = normalize(d);
    } else {
        if (r.has("direction"))
            r.failAt(r.child("direction"), "a point light has no direction (use position)");
        l.position = r.requiredVec3("position");
    }
    return l;
}

/// A radiance at `key`: a number or RGB, or {"color" or "temperature" (a blackbody's colour of
/// luminance 1), "intensity"}; `fallback` where the key is absent.
/// The radiance an object gives by "color" or "temperature", times "intensity".
Vec3 radianceOf(const Reader& e)
{
    if (e.has("color") && e.has("temperature")) e.fail("give a color or a temperature, not both");
    Vec3 color = e.vec3("color", Vec3(1.0f), 0.0, 1e12, true);
    // A blackbody's luminance at 500 K is 2e-10 of its luminance at 1000 K: nothing shows.
    if (e.has("temperature")) color = blackbodyColor(e.requiredNumber("temperature", 500, 1e5));
    return color * float(e.number("intensity", 1.0, 0.0, 1e12));
}

Vec3 readRadiance(const Reader& r, const char* key, Vec3 fallback)
{
    if (!r.has(key) || !r.raw(key).is_object()) return r.vec3(key, fallback, 0.0, 1e12, true);
    const Reader e = r.sub(r.raw(key), r.child(key));
    e.allow({"color", "temperature", "intensity"});
    return radianceOf(e);
}

/// A file a scene names: `file` itself where absolute, else relative to the scene's folder.
std::string fromSceneFolder(const std::string& sceneFile, const std::string& file)
{
    const std::filesystem::path base = std::filesystem::path(sceneFile).parent_path();
    return std::filesystem::path(file).is_absolute() ? file : (base / file).string();
}

/// The environment at `environment`: a radiance from every direction (a number, RGB, or
/// {"color" or "temperature", "intensity"}); {"gradient": {"zenith", "horizon"}, "intensity"};
/// or {"map": FILE.exr, "rotation": degrees, "intensity"}. The object forms take "samples",
/// the directions per lit sample.
EnvironmentSpec readEnvironment(const Reader& r, const std::string& sceneFile)
{
    if (!r.raw("environment").is_object())
        return constantEnvironment(readRadiance(r, "environment", Vec3(0.0f)));
    const Reader e = r.sub(r.raw("environment"), "environment");
    e.allow({"color", "temperature", "gradient", "map", "rotation", "intensity", "samples"});
    const int samples = e.integer("samples", 1, 1, 1024);
    const int forms =
        int(e.has("gradient")) + int(e.has("map")) + int(e.has("color") || e.has("temperature"));
    if (forms > 1) e.fail("give one of color (or temperature), gradient and map");
    if (e.has("rotation") && !e.has("map")) e.failAt(e.child("rotation"), "turns a map only");
    EnvironmentSpec env;
    const float intensity = float(e.number("intensity", 1.0, 0.0, 1e12));
    if (e.has("gradient")) {
        const Reader g = e.sub(e.raw("gradient"), e.child("gradient"));
        g.allow({"zenith", "horizon"});
        if (!g.has("zenith") || !g.has("horizon"))
            g.fail("give the colours at the zenith and at the horizon");
        env = gradientEnvironment(g.vec3("zenith", Vec3(), 0.0, 1e12, true) * intensity,
                                  g.vec3("horizon", Vec3(), 0.0, 1e12, true) * intensity);
    } else if (e.has("map")) {
        const std::string file = e.string("map", "");
        if (file.empty()) e.failAt(e.child("map"), "expected an EXR file's name");
        const float rotation = float(e.number("rotation", 0.0, -360.0, 360.0));
        try {
            env = loadEnvironmentMap(fromSceneFolder(sceneFile, file), intensity, rotation);
        } catch (const ImageError& err) {
            e.failAt(e.child("map"), err.what());
        }
    } else {
        env = constantEnvironment(radianceOf(e));
    }
    env.samples = samples;
    return env;
}

FieldLeaf readField(const Reader& r);
std::string gridPath(const Reader& r, const std::string& file, const std::string& sceneFile,
                     const SceneOptions& options);

/// An emitter's f(x): {"field": FIELD}, a procedural field, or {"grid": NAME, "file": F}, a
/// float grid of F where given, else of the density's grid file (`densityFile`, parsed once for
/// both).
EmissionSource readEmissionSource(const Reader& o, const std::string& sceneFile,
                                  const SceneOptions& options, const GridFile* densityFile)
{
    if (o.has("field") && o.has("grid")) o.fail("give a field or a grid, not both");
    if (o.has("field")) return readField(o.sub(o.raw("field"), o.child("field")));
    if (!o.has("grid")) o.fail("missing key 'field' (a procedural field) or 'grid'");
    LoadOptions lo = options.grid;
    lo.gridName = o.string("grid", "");
    lo.brickTable = true;  // emission is sampled at every step of every ray
    if (lo.gridName.empty()) o.failAt(o.child("grid"), "expected a grid's name");
    if (!o.has("file") && !densityFile)
        o.failAt(o.child("grid"),
                 "a grid of the density's file needs a grid density (or give 'file')");
    std::shared_ptr<LoadedGrid> grid;
    try {
        grid = o.has("file") ? loadGrid(gridPath(o, o.string("file", ""), sceneFile, options), lo)
                             : densityFile->load(lo);
    } catch (const VolumeError& e) {
        o.failAt(o.child(o.has("file") ? "file" : "grid"), e.what());
    }
    return EmissionSource(makeGridField(*grid, 1.0f, true), grid);
}

/// medium.emission: a radiance (readRadiance); an emission field times a colour, {"field" or
/// "grid", "color", "intensity"}; or a temperature field, {"temperature": {"field" or "grid",
/// "scale", "offset"}, "intensity"} (docs/scene-format.md).
void readEmission(const Reader& r, Medium& m, const std::string& sceneFile,
                  const SceneOptions& options, const GridFile* densityFile, Scene& scene)
{
    EmitterSpec& emitter = scene.job.emitter;
    const bool object = r.has("emission") && r.raw("emission").is_object();
    const Reader e = object ? r.sub(r.raw("emission"), r.child("emission")) : r;
    if (object && e.has("temperature") && e.raw("temperature").is_object()) {
        e.allow({"temperature", "intensity"});
        const Reader t = e.sub(e.raw("temperature"), e.child("temperature"));
        t.allow({"field", "grid", "file", "scale", "offset"});
        EmissionSource source = readEmissionSource(t, sceneFile, options, densityFile);
        const float scale = float(t.requiredNumber("scale", 1e-6, 1e6));
        const float offset = float(t.number("offset", 0.0, -1e6, 1e6));
        try {
            emitter = temperatureEmitter(std::move(source), scale, offset);
        } catch (const std::invalid_argument& x) {
            t.fail(x.what());
        }
        m.emission = Vec3(float(e.number("intensity", 1.0, 0.0, 1e12)));
    } else if (object && (e.has("field") || e.has("grid"))) {
        e.allow({"field", "grid", "file", "color", "intensity"});
        emitter = fieldEmitter(readEmissionSource(e, sceneFile, options, densityFile));
        m.emission = e.vec3("color", Vec3(1.0f), 0.0, 1e12, true) *
                     float(e.number("intensity", 1.0, 0.0, 1e12));
    } else {
        m.emission = readRadiance(r, "emission", m.emission);
    }
}

Medium readMedium(const Reader& r, const std::string& sceneFile, const SceneOptions& options,
                  const GridFile* densityFile, Scene& scene)
{
    r.allow({"sigma_a", "sigma_s", "g", "emission"});
    Medium m;
    m.sigmaA = r.vec3("sigma_a", m.sigmaA, 0.0, 1e12, true);
    m.sigmaS = r.vec3("sigma_s", m.sigmaS, 0.0, 1e12, true);
    m.g = float(r.number("g", m.g, -0.999, 0.999));
    readEmission(r, m, sceneFile, options, densityFile, scene);
    if (maxComponent(m.emission) > 0.0f && !m.emits())
        r.failAt(r.child("emission"),
                 "an emitting medium needs absorption (sigma_a > 0 where it emits): absorbing "
                 "media emit");
    return m;
}

Bounds readBox(const Reader& r)
{
    Bounds b{r.requiredVec3("min"), r.requiredVec3("max")};
    if (b.lo.x >= b.hi.x || b.lo.y >= b.hi.y || b.lo.z >= b.hi.z)
        r.fail("min must be below max on every axis");
    return b;
}

FieldLeaf readField(const Reader& r)
{
    FieldLeaf f;
    f.kind = r.choice<FieldKind>("type", "",
                                 {{"box", FieldKind::ConstantBox},
                                  {"sphere", FieldKind::ConstantSphere},
                                  {"sphere-cutout", FieldKind::SphereCutout},
                                  {"noise", FieldKind::Noise},
                                  {"fog", FieldKind::LayeredFog},
                                  {"ramp", FieldKind::LinearRamp}});
    constexpr double kBig = 1e12;
    switch (f.kind) {
        case FieldKind::ConstantBox:
            r.allow({"type", "min", "max", "density"});
            f.box.box = readBox(r);
            f.box.density = float(r.number("density", 1.0, 0.0, kBig));
            break;
        case FieldKind::ConstantSphere:
            r.allow({"type", "center", "radius", "density"});
            f.sphere.center = r.vec3("center", Vec3());
            f.sphere.radius = float(r.requiredNumber("radius", 1e-9, kBig));
            f.sphere.density = float(r.number("density", 1.0, 0.0, kBig));
            break;
        case FieldKind::SphereCutout:
            r.allow({"type", "center", "radius", "cut_center", "cut_radius", "density", "edge"});
            f.cutout.center = r.vec3("center", Vec3());
            f.cutout.radius = float(r.requiredNumber("radius", 1e-9, kBig));
            f.cutout.cutCenter = r.requiredVec3("cut_center");
            f.cutout.cutRadius = float(r.requiredNumber("cut_radius", 0.0, kBig));
            f.cutout.density = float(r.number("density", 1.0, 0.0, kBig));
            f.cutout.edge = float(r.number("edge", 0.0, 0.0, kBig));
            break;
        case FieldKind::Noise:
            r.allow({"type", "center", "radii", "density", "frequency", "octaves", "lacunarity",
                     "gain", "amplitude", "threshold", "warp", "seed"});
            f.noise.center = r.vec3("center", Vec3());
            f.noise.radii = r.vec3("radii", Vec3(1.0f), 1e-9, kBig, true);
            f.noise.density = float(r.number("density", 1.0, 0.0, kBig));
            f.noise.frequency = float(r.number("frequency", f.noise.frequency, 0.0, 1e6));
            f.noise.octaves = r.integer("octaves", f.noise.octaves, 1, 16);
            f.noise.lacunarity = float(r.number("lacunarity", f.noise.lacunarity, 1.0, 16.0));
            f.noise.gain = float(r.number("gain", f.noise.gain, 0.0, 1.0));
            f.noise.amplitude = float(r.number("amplitude", f.noise.amplitude, 0.0, 100.0));
            f.noise.threshold = float(r.number("threshold", f.noise.threshold, -100.0, 0.999));
            f.noise.warp = float(r.number("warp", f.noise.warp, 0.0, 100.0));
            f.noise.seed = uint32_t(r.integer("seed", 0, 0, 1 << 30));
            break;
        case FieldKind::LayeredFog: {
            r.allow({"type", "min", "max", "layers"});
            f.fog.box = readBox(r);
            if (!r.has("layers") || !r.raw("layers").is_array() || r.raw("layers").empty())
                r.failAt(r.child("layers"), "expected a non-empty array of layers");
            const json& layers = r.raw("layers");
            if (layers.size() > size_t(LayeredFog::kMaxLayers))
                r.failAt(r.child("layers"), "at most 8 layers");
            for (size_t i = 0; i < layers.size(); ++i) {
                const Reader l =
                    r.sub(layers[i], r.child("layers") + "[" + std::to_string(i) + "]");
                l.allow({"density", "base", "falloff"});
                FogLayer& layer = f.fog.layers[f.fog.count++];
                layer.density = float(l.number("density", 0.1, 0.0, kBig));
                layer.base = float(l.number("base", 0.0, -kBig, kBig));
                layer.falloff = float(l.number("falloff", 1.0, 1e-6, kBig));
            }
            // exp(-(y - base) / falloff) must stay finite over the box.
            for (int i = 0; i < f.fog.count; ++i)
                if ((f.fog.layers[i].base - f.fog.box.lo.y) / f.fog.layers[i].falloff > 80.0f)
                    r.failAt(r.child("layers"),
                             "a layer's density overflows at the bottom of the box (base far above "
                             "min.y)");
            break;
        }
        case FieldKind::LinearRamp:
            r.allow({"type", "min", "max", "offset", "gradient"});
            f.ramp.box = readBox(r);
            f.ramp.offset = float(r.number("offset", 0.0, -kBig, kBig));
            f.ramp.gradient = r.vec3("gradient", f.ramp.gradient);
            break;
    }
    if (f.bounds().empty()) r.fail("the field is empty");
    return f;
}

/// A grid file's path: `file` (r's key "file") relative to the scene's folder, with the frame
/// number put into its pattern where a frame is rendered.
std::string gridPath(const Reader& r, const std::string& file, const std::string& sceneFile,
                     const SceneOptions& options)
{
    std::string path = fromSceneFolder(sceneFile, file);
    if (options.frame >= 0) {
        try {
            path = withFrame(path, options.frame);
        } catch (const std::invalid_argument& e) {
            r.failAt(r.child("file"), e.what());
        }
    }
    return path;
}

/// The grids other than the density's that a scene takes from the density's file: an
/// emitter's grid named without a file of its own (readEmissionSource), read in one pass with
/// the density's.
std::vector<std::string> emissionGridsOfTheDensityFile(const json& scene)
{
    std::vector<std::string> names;
    if (!scene.is_object() || !scene.contains("medium") || !scene["medium"].is_object()) return {};
    const json& medium = scene["medium"];
    if (!medium.contains("emission") || !medium["emission"].is_object()) return {};
    const json& e = medium["emission"];
    const json& source =
        e.contains("temperature") && e["temperature"].is_object() ? e["temperature"] : e;
    if (source.contains("grid") && source["grid"].is_string() && !source.contains("file"))
        names.push_back(source["grid"].get<std::string>());
    return names;
}

/// A "grid" density: {"type": "grid", "file": "x.vdb", "grid": "density", "scale": 1, "skip_empty":
/// true}. Returns its file, opened, for the other grids the scene may take from it (`others`,
/// read with it).
std::unique_ptr<GridFile> readGridField(const Reader& r, const std::string& sceneFile,
                                        const SceneOptions& options,
                                        const std::vector<std::string>& others, Scene& scene)
{
    r.allow({"type", "file", "grid", "scale", "skip_empty"});
    const std::string file = r.string("file", "");
    if (file.empty()) r.fail("missing key 'file'");
    const std::string path = gridPath(r, file, sceneFile, options);
    LoadOptions lo = options.grid;
    lo.gridName = r.string("grid", "");
    const float scale = float(r.number("scale", 1.0, 0.0, 1e12));
    const bool skip = r.boolean("skip_empty", options.skipEmpty) && options.skipEmpty;
    std::unique_ptr<GridFile> opened;
    std::vector<std::string> wanted{lo.gridName};
    for (const std::string& name : others)
        if (std::find(wanted.begin(), wanted.end(), name) == wanted.end()) wanted.push_back(name);
    try {
        opened = std::make_unique<GridFile>(path, wanted, lo.nan);
        scene.grid = opened->load(lo);
    } catch (const VolumeError& e) {
        r.failAt(r.child("file"), e.what());
    }
    scene.warnings = scene.grid->warnings;
    scene.density.hasGrid = true;
    scene.density.grid = makeGridField(*scene.grid, scale, skip);
    scene.density.gridOwner = scene.grid;
    return opened;
}

/// The mesh's placement: {"translate": [x, y, z], "scale": s or [x, y, z], "rotate": [x, y, z]
/// degrees about x, then y, then z} applied as scale, rotate, translate; or {"matrix": 12 or 16
/// numbers, row-major}.
Affine readTransform(const Reader& r)
{
    r.allow({"translate", "scale", "rotate", "matrix"});
    Affine a;
    if (r.has("matrix")) {
        if (r.has("translate") || r.has("scale") || r.has("rotate"))
            r.fail("give either 'matrix' or translate/scale/rotate");
        const json& m = r.raw("matrix");
        if (!m.is_array() || (m.size() != 12 && m.size() != 16))
            r.failAt(r.child("matrix"), "expected 12 or 16 numbers (row-major)");
        for (size_t i = 0; i < m.size(); ++i) {
            if (!m[i].is_number() || !std::isfinite(m[i].get<double>()))
                r.failAt(r.child("matrix") + "[" + std::to_string(i) + "]", "expected a number");
            if (i < 12) a.m[i] = m[i].get<float>();
        }
    } else {
        const Vec3 s = r.vec3("scale", Vec3(1.0f), -1e12, 1e12, true);
        const Vec3 deg = r.vec3("rotate", Vec3(0.0f), -1e6, 1e6);
        const Vec3 t = r.vec3("translate", Vec3(0.0f));
        const double rx = deg.x * kPi / 180.0, ry = deg.y * kPi / 180.0, rz = deg.z * kPi / 180.0;
        const double cx = std::cos(rx), sx = std::sin(rx), cy = std::cos(ry), sy = std::sin(ry),
                     cz = std::cos(rz), sz = std::sin(rz);
        // R = Rz * Ry * Rx (x first).
        const double R[3][3] = {{cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx},
                                {sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx},
                                {-sy, cy * sx, cy * cx}};
        for (int i = 0; i < 3; ++i) {
            for (int j = 0; j < 3; ++j) a.m[4 * i + j] = float(R[i][j] * s[j]);
            a.m[4 * i + 3] = t[i];
        }
    }
    const float* m = a.m;
    const double det = double(m[0]) * (double(m[5]) * m[10] - double(m[6]) * m[9]) -
                       double(m[1]) * (double(m[4]) * m[10] - double(m[6]) * m[8]) +
                       double(m[2]) * (double(m[4]) * m[9] - double(m[5]) * m[8]);
    if (!(std::fabs(det) > 1e-30)) r.fail("the transform is singular (determinant 0)");
    return a;
}

/// "bounds": {"mesh": "shape.obj", "transform": {...}, "parity": false}. The mesh must be
/// closed unless "parity" is true (then crossings bound it by parity, with a warning).
void readBounds(const Reader& r, const std::string& sceneFile, Scene& scene)
{
    r.allow({"mesh", "transform", "parity"});
    const std::string file = r.string("mesh", "");
    if (file.empty()) r.fail("missing key 'mesh'");
    const std::string path = fromSceneFolder(sceneFile, file);
    const Affine toWorld = r.has("transform")
                               ? readTransform(r.sub(r.raw("transform"), r.child("transform")))
                               : Affine{};
    const bool parity = r.boolean("parity", false);
    TriangleMesh mesh;
    size_t dropped = 0;
    try {
        mesh = loadMesh(path, toWorld, &dropped);
    } catch (const MeshError& e) {
        r.failAt(r.child("mesh"), e.what());
    }
    MeshReport report = analyzeMesh(mesh);
    report.degenerateDropped = dropped;
    if (dropped)
        scene.warnings.push_back(path + ": " + std::to_string(dropped) +
                                 " degenerate triangles (zero area) dropped");
    if (!report.closed()) {
        const std::string what = path + ": the mesh is not closed (" +
                                 std::to_string(report.boundaryEdges) + " boundary edges, " +
                                 std::to_string(report.nonManifoldEdges) + " non-manifold edges)";
        if (!parity)
            r.failAt(r.child("mesh"), what + "; set \"parity\": true to bound by crossing parity");
        scene.warnings.push_back(what + "; bounding by crossing parity, as asked");
    } else if (parity) {
        scene.warnings.push_back(path + ": \"parity\" given, but the mesh is closed");
    }
    scene.meshReport = report;
    scene.mesh = std::make_shared<MeshBvh>(buildBvh(mesh));
    scene.density.hasBounds = true;
    scene.density.bounds = scene.mesh->view();
    scene.density.boundsOwner = scene.mesh;
}

void readRender(const Reader& r, Scene& scene)
{
    r.allow({"resolution",
             "steps",
             "step_size",
             "step_size_voxels",
             "shadow_steps",
             "shadow_step_size",
             "shadow_step_size_voxels",
             "attenuation",
             "jitter",
             "spp",
             "seed",
             "cutoff",
             "roulette",
             "shadow_roulette",
             "min_density",
             "exposure",
             "estimator",
             "step_depth",
             "transport",
             "bounces",
             "octaves"});
    RenderJob& job = scene.job;
    if (r.has("resolution")) {
        const json& res = r.raw("resolution");
        const std::string p = r.child("resolution");
        if (!res.is_array() || res.size() != 2 || !res[0].is_number_integer() ||
            !res[1].is_number_integer())
            r.failAt(p, "expected [width, height] as two integers");
        const long w = res[0].get<long>(), h = res[1].get<long>();
        if (w < 1 || h < 1 || w > 65536 || h > 65536)
            r.failAt(p, "width and height must be between 1 and 65536");
        job.width = int(w);
        job.height = int(h);
    }
    MarchSettings& m = job.march;
    m.steps = r.integer("steps", m.steps, 1, 100000000);
    m.stepSize = float(r.number("step_size", 0.0, 0.0, 1e12));
    m.shadowSteps = r.integer("shadow_steps", m.shadowSteps, 0, 100000000);
    m.shadowStepSize = float(r.number("shadow_step_size", 0.0, 0.0, 1e12));
    scene.stepVoxels = float(r.number("step_size_voxels", 0.0, 0.0, 1e9));
    scene.shadowStepVoxels = float(r.number("shadow_step_size_voxels", 0.0, 0.0, 1e9));
    if (scene.stepVoxels > 0.0f && m.stepSize > 0.0f)
        r.fail("give step_size or step_size_voxels, not both");
    if (scene.shadowStepVoxels > 0.0f && m.shadowStepSize > 0.0f)
        r.fail("give shadow_step_size or shadow_step_size_voxels, not both");
    if ((scene.stepVoxels > 0.0f || scene.shadowStepVoxels > 0.0f) && !scene.density.hasGrid)
        r.fail("steps in voxels need a grid density");
    m.attenuation = r.choice<Attenuation>("attenuation", "optical-depth", kAttenuationNames);
    m.estimator = r.choice<Estimator>("estimator", "march", kEstimatorNames);
    m.stepDepth = float(r.number("step_depth", m.stepDepth, 1e-6, 100.0));
    m.jitter = r.boolean("jitter", false);
    m.spp = r.integer("spp", 1, 1, 65536);
    m.seed = uint32_t(r.integer("seed", 0, 0, 1 << 30));
    m.cutoff = float(r.number("cutoff", 0.0, 0.0, 0.999));
    if (r.has("roulette")) scene.roulette = float(r.number("roulette", 0.0, 0.0, 0.999));
    if (r.has("shadow_roulette"))
        scene.shadowRoulette = float(r.number("shadow_roulette", 0.0, 0.0, 0.999));
    m.minDensity = float(r.number("min_density", 0.0, 0.0, 1e30));
    scene.exposure = float(r.number("exposure", 0.0, -50.0, 50.0));
    m.bounces = r.integer("bounces", 1, 1, 1000000);
    m.transport = r.choice<Transport>(
        "transport", transportName(transportForBounces(m.bounces, Transport::Single)),
        kTransportNames);
    if (m.transport != Transport::Path && m.bounces > 1)
        r.failAt(r.child("bounces"), std::string("the ") + transportName(m.transport) +
                                         " transport scatters once: use transport path");
    if (r.has("octaves")) {
        if (m.transport != Transport::Octaves)
            r.failAt(r.child("octaves"), "octaves need \"transport\": \"octaves\"");
        const Reader o = r.sub(r.raw("octaves"), r.child("octaves"));
        o.allow({"count", "a", "b", "c"});
        m.octaves.count = o.integer("count", Octaves::kApproximation, 2, 64);
        m.octaves.a = float(o.number("a", m.octaves.a, 1e-6, 1.0));
        m.octaves.b = float(o.number("b", m.octaves.b, 1e-6, 1.0));
        m.octaves.c = float(o.number("c", m.octaves.c, 0.0, 1.0));
    } else if (m.transport == Transport::Octaves) {
        m.octaves.count = Octaves::kApproximation;
    }
}

}  // namespace

Scene parseScene(const std::string& text, const std::string& name, const SceneOptions& options)
{
    json root;
    try {
        root = json::parse(text);
    } catch (const json::exception& e) {
        // nlohmann's message, after its "[json.exception.KIND.ID] " tag, carries the line and
        // column of a syntax error, or the number that overflows a double.
        std::string what = e.what();
        const auto tag = what.find("] ");
        if (what.rfind("[json.exception.", 0) == 0 && tag != std::string::npos)
            what.erase(0, tag + 2);
        throw SceneError(name + ": not valid JSON: " + what);
    }
    const Reader r(root, "", name);
    r.allow({"camera", "lights", "medium", "density", "bounds", "render", "environment"});
    Scene scene;
    if (r.has("camera")) scene.job.camera = readCamera(Reader(r.raw("camera"), "camera", name));
    if (r.has("lights")) {
        const json& lights = r.raw("lights");
        if (!lights.is_array()) r.failAt("lights", "expected an array");
        if (lights.size() > 1024) r.failAt("lights", "at most 1024 lights");
        for (size_t i = 0; i < lights.size(); ++i) {
            const Reader light(lights[i], "lights[" + std::to_string(i) + "]", name);
            std::string lightName;
            scene.job.lights.push_back(readLight(light, "light" + std::to_string(i), lightName));
            if (std::find(scene.lightNames.begin(), scene.lightNames.end(), lightName) !=
                scene.lightNames.end())
                light.failAt(light.child("name"), "another light has the name '" + lightName + "'");
            scene.lightNames.push_back(lightName);
        }
    }
    if (!r.has("density")) r.fail("missing key 'density'");
    const json& density = r.raw("density");
    std::unique_ptr<GridFile> densityFile;  // held while the scene is read, then let go
    if (density.is_object() && density.contains("type") && density["type"] == "grid") {
        densityFile = readGridField(Reader(density, "density", name), name, options,
                                    emissionGridsOfTheDensityFile(root), scene);
    } else if (density.is_array()) {
        if (density.empty() || density.size() > size_t(FieldSum::kMaxLeaves))
            r.failAt("density", "expected 1 to 8 fields");
        for (size_t i = 0; i < density.size(); ++i) {
            const Reader leaf(density[i], "density[" + std::to_string(i) + "]", name);
            if (leaf.has("type") && leaf.raw("type") == "grid")
                leaf.failAt(leaf.child("type"), "a grid cannot be summed with other fields");
            scene.density.leaves.push_back(readField(leaf));
        }
    } else {
        scene.density.leaves.push_back(readField(Reader(density, "density", name)));
    }
    // After the density: an emitter's grid comes from the density's file by default.
    if (r.has("medium"))
        scene.job.medium = readMedium(Reader(r.raw("medium"), "medium", name), name, options,
                                      densityFile.get(), scene);
    if (r.has("bounds")) readBounds(Reader(r.raw("bounds"), "bounds", name), name, scene);
    if (r.has("render")) readRender(Reader(r.raw("render"), "render", name), scene);
    if (r.has("environment")) scene.job.environment = readEnvironment(r, name);
    applyVoxelSteps(scene);
    settleRoulette(scene);
    return scene;
}

void settleRoulette(Scene& scene)
{
    MarchSettings& m = scene.job.march;
    const bool plays = !isTracking(m.estimator) && m.transport != Transport::Path;
    // The octaves raise shadow transmittances to powers, which a roulette's would bias.
    const bool linear = m.transport != Transport::Octaves;
    m.roulette = scene.roulette.value_or(plays && linear ? kDefaultRoulette : 0.0f);
    m.shadowRoulette = scene.shadowRoulette.value_or(plays ? kDefaultShadowRoulette : 0.0f);
}

void useGrid(Scene& scene, std::shared_ptr<LoadedGrid> grid)
{
    const bool had = scene.density.hasGrid;
    const bool skipEmpty = !had || scene.density.grid.skipEmpty;
    const float scale = had ? scene.density.grid.scale : 1.0f;
    scene.grid = std::move(grid);
    scene.warnings = scene.grid->warnings;
    scene.density.leaves.clear();
    scene.density.hasGrid = true;
    scene.density.grid = makeGridField(*scene.grid, scale, skipEmpty);
    scene.density.gridOwner = scene.grid;
    applyVoxelSteps(scene);
}

void applyVoxelSteps(Scene& scene)
{
    if (!scene.grid) return;
    // The smallest voxel dimension: a step of one voxel never skips a voxel along any axis.
    const double* vs = scene.grid->info.voxelSize;
    const float voxel = float(std::min(vs[0], std::min(vs[1], vs[2])));
    if (scene.stepVoxels > 0.0f) scene.job.march.stepSize = scene.stepVoxels * voxel;
    if (scene.shadowStepVoxels > 0.0f)
        scene.job.march.shadowStepSize = scene.shadowStepVoxels * voxel;
}

Scene sceneForGrid(const std::string& path, const std::string& gridName,
                   const SceneOptions& options)
{
    Scene scene;
    LoadOptions lo = options.grid;
    lo.gridName = gridName;
    scene.grid = loadGrid(path, lo);
    scene.warnings = scene.grid->warnings;
    scene.density.hasGrid = true;
    scene.density.grid = makeGridField(*scene.grid, 1.0f, options.skipEmpty);
    scene.density.gridOwner = scene.grid;
    const Bounds b = scene.density.grid.worldBox;
    const Vec3 center = (b.lo + b.hi) * 0.5f;
    const Vec3 size = b.hi - b.lo;
    const float radius = 0.5f * length(size);
    Camera& cam = scene.job.camera;
    cam.fovDegrees = 40.0f;
    cam.lookAt = center;
    const float distance = 1.15f * radius / std::tan(0.5f * cam.fovDegrees * kPi / 180.0f);
    cam.position = center + normalize(Vec3(0.35f, 0.25f, 1.0f)) * distance;
    scene.job.lights.push_back(
        Light{LightType::Directional, normalize(Vec3(0.5f, 1.0f, 0.3f)), Vec3(), Vec3(1.0f), 4.0f});
    scene.lightNames.push_back("key");
    // Optical depth about 6 across the smallest extent at the grid's largest density.
    const float maxDensity = std::max(scene.density.grid.maxValue, 1e-12f);
    const float extent = std::max(minComponent(size), 1e-12f);
    const float sigmaT = 6.0f / (maxDensity * extent);
    scene.job.medium.sigmaS = Vec3(0.95f * sigmaT);
    scene.job.medium.sigmaA = Vec3(0.05f * sigmaT);
    scene.job.medium.g = 0.3f;
    scene.stepVoxels = 1.0f;
    scene.shadowStepVoxels = 2.0f;
    applyVoxelSteps(scene);
    settleRoulette(scene);
    return scene;
}

Scene loadScene(const std::string& path, const SceneOptions& options)
{
    std::error_code ec;
    if (std::filesystem::is_directory(path, ec))
        throw SceneError(path + ": is a folder, not a scene file");
    std::ifstream in(path, std::ios::binary);
    if (!in) throw SceneError(path + ": cannot open the file");
    std::ostringstream text;
    text << in.rdbuf();
    if (in.bad()) throw SceneError(path + ": read error");
    return parseScene(text.str(), path, options);
}

namespace {

/// Where `text`'s frame patterns (%d, %0Nd) begin and how long each is.
std::vector<std::pair<size_t, size_t>> framePatterns(const std::string& text)
{
    std::vector<std::pair<size_t, size_t>> found;
    for (size_t i = 0; i < text.size(); ++i) {
        if (text[i] != '%') continue;
        size_t j = i + 1;
        while (j < text.size() && std::isdigit(static_cast<unsigned char>(text[j]))) ++j;
        if (j < text.size() && text[j] == 'd') found.emplace_back(i, j + 1 - i);
    }
    return found;
}

}  // namespace

bool hasFramePattern(const std::string& path) { return !framePatterns(path).empty(); }

std::string withFrame(const std::string& pattern, int frame)
{
    const auto found = framePatterns(pattern);
    if (found.empty()) return pattern;
    if (found.size() > 1)
        throw std::invalid_argument(pattern + ": more than one frame number pattern");
    const auto [at, length] = found.front();
    const std::string spec = pattern.substr(at, length);
    const int width = length > 2 ? std::atoi(spec.c_str() + 1) : 0;
    std::string number = std::to_string(frame);
    if (int(number.size()) < width) number.insert(0, size_t(width) - number.size(), '0');
    return pattern.substr(0, at) + number + pattern.substr(at + length);
}

Attenuation attenuationFromName(const std::string& name)
{
    Attenuation a{};
    if (!valueIn(kAttenuationNames, name, a))
        throw std::invalid_argument("unknown attenuation '" + name + "' (" +
                                    listOf(kAttenuationNames) + ")");
    return a;
}

Estimator estimatorFromName(const std::string& name)
{
    Estimator e{};
    if (!valueIn(kEstimatorNames, name, e))
        throw std::invalid_argument("unknown estimator '" + name + "' (" + listOf(kEstimatorNames) +
                                    ")");
    return e;
}

}  // namespace vdbm
