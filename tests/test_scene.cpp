// Scene files: each kind of malformed scene gives its own error, naming the key path.
#include "cli/image_io.h"
#include "cli/scene.h"
#include "core/blackbody.h"

#include <ImfRgbaFile.h>
#include <ImfStandardAttributes.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <string>
#include <utility>
#include <vector>

namespace vdbm {
namespace {

const std::string kDensity = R"("density": {"type": "sphere", "radius": 1})";

std::string errorOf(const std::string& text, const std::string& name = "scene.json")
{
    try {
        parseScene(text, name);
    } catch (const SceneError& e) {
        return e.what();
    }
    return "(no error)";
}

TEST(Scene, ParsesAFullScene)
{
    const Scene s = parseScene(R"({
      "camera": {"type": "orthographic", "position": [0, 0, 5], "lookat": [0, 0, 0], "frame": 3},
      "lights": [{"type": "directional", "direction": [0, 2, 0], "intensity": 2},
                 {"type": "point", "position": [1, 2, 3], "color": [1, 0.5, 0.25]}],
      "medium": {"sigma_a": [0.1, 0.2, 0.3], "sigma_s": 2, "g": 0.5},
      "density": [{"type": "noise", "radii": [1, 2, 3], "octaves": 3},
                  {"type": "fog", "min": [-1, 0, -1], "max": [1, 1, 1], "layers": [{"density": 0.2, "falloff": 0.5}]}],
      "render": {"resolution": [320, 200], "steps": 99, "shadow_steps": 0, "attenuation": "powf", "jitter": true,
                 "estimator": "adaptive", "step_depth": 0.3}
    })",
                               "scene.json");
    EXPECT_EQ(s.job.camera.projection, Projection::Orthographic);
    EXPECT_FLOAT_EQ(s.job.camera.frameWidth, 3.0f);
    ASSERT_EQ(s.job.lights.size(), 2u);
    EXPECT_FLOAT_EQ(s.job.lights[0].direction.y, 1.0f);  // normalized
    EXPECT_EQ(s.job.lights[1].type, LightType::Point);
    EXPECT_FLOAT_EQ(s.job.medium.sigmaS.z, 2.0f);
    ASSERT_EQ(s.density.leaves.size(), 2u);
    EXPECT_EQ(s.density.leaves[0].noise.octaves, 3);
    EXPECT_FLOAT_EQ(s.density.leaves[1].fog.layers[0].falloff, 0.5f);
    EXPECT_EQ(s.job.width, 320);
    EXPECT_EQ(s.job.march.steps, 99);
    EXPECT_EQ(s.job.march.shadowSteps, 0);
    EXPECT_EQ(s.job.march.attenuation, Attenuation::Powf);
    EXPECT_TRUE(s.job.march.jitter);
    EXPECT_EQ(s.job.march.estimator, Estimator::Adaptive);
    EXPECT_FLOAT_EQ(s.job.march.stepDepth, 0.3f);
}

TEST(Scene, MalformedScenesNameTheKeyAndTheProblem)
{
    struct Case {
        std::string text, message;
    };
    const Case cases[] = {
        {"{", "scene.json: not valid JSON: parse error"},
        {"[1, 2]", "scene.json: expected an object"},
        {"{}", "scene.json: missing key 'density'"},
        {"{" + kDensity +
             R"(, "lights": [{"type": "point", "position": [0,0,0]}, {"direction": [0,1,0], "intensity": "x"}]})",
         "scene.json: lights[1].intensity: expected a number"},
        {"{" + kDensity + R"(, "lights": {}})", "scene.json: lights: expected an array"},
        {"{" + kDensity + R"(, "lights": [{"type": "spot", "direction": [0,1,0]}]})",
         "scene.json: lights[0].type: 'spot' is not one of: directional, point"},
        {"{" + kDensity + R"(, "lights": [{"type": "directional"}]})",
         "scene.json: lights[0]: missing key 'direction'"},
        {"{" + kDensity + R"(, "lights": [{"direction": [0, 0, 0]}]})",
         "scene.json: lights[0].direction: must not be zero"},
        {"{" + kDensity + R"(, "lights": [{"direction": [0, 1]}]})",
         "scene.json: lights[0].direction: expected an array of 3 numbers"},
        {"{" + kDensity + R"(, "lights": [{"direction": [0, 1, 0], "intensity": -1}]})",
         "scene.json: lights[0].intensity: must be between 0 and"},
        {"{" + kDensity + R"(, "camera": {"fov": 200}})",
         "scene.json: camera.fov: must be between"},
        {"{" + kDensity + R"(, "camera": {"position": [0,0,0], "lookat": [0,0,0]}})",
         "scene.json: camera: position and lookat must differ"},
        {"{" + kDensity + R"(, "camera": {"position": [0,5,0], "lookat": [0,0,0], "up": [0,1,0]}})",
         "scene.json: camera: up must not be parallel"},
        {"{" + kDensity + R"(, "camera": {"zoom": 2}})", "scene.json: camera.zoom: unknown key"},
        {"{" + kDensity + R"(, "colour": 1})", "scene.json: colour: unknown key"},
        {"{" + kDensity + R"(, "medium": {"sigma_s": [1, 2]}})",
         "scene.json: medium.sigma_s: expected a number or an array of 3 numbers"},
        {"{" + kDensity + R"(, "medium": {"g": 1}})", "scene.json: medium.g: must be between"},
        {R"({"density": {"type": "cube"}})", "scene.json: density.type: 'cube' is not one of"},
        {R"({"density": {"type": "sphere"}})", "scene.json: density: missing key 'radius'"},
        {R"({"density": {"type": "box", "min": [0,0,0], "max": [1,0,1]}})",
         "scene.json: density: min must be below max on every axis"},
        {R"({"density": []})", "scene.json: density: expected 1 to 8 fields"},
        {R"({"density": [{"type": "sphere", "radius": 1}, {"type": "noise", "octaves": 2.5}]})",
         "scene.json: density[1].octaves: expected an integer"},
        {R"({"density": {"type": "fog", "min": [0,0,0], "max": [1,1,1], "layers": [{"density": 1, "height": 2}]}})",
         "scene.json: density.layers[0].height: unknown key"},
        {R"({"density": {"type": "fog", "min": [0,0,0], "max": [1,1,1]}})",
         "scene.json: density.layers: expected a non-empty array"},
        {"{" + kDensity + R"(, "render": {"resolution": [0, 10]}})",
         "scene.json: render.resolution: width and height must be between 1 and 65536"},
        {"{" + kDensity + R"(, "render": {"steps": 0}})",
         "scene.json: render.steps: must be between 1 and"},
        {"{" + kDensity + R"(, "render": {"attenuation": "fast"}})",
         "scene.json: render.attenuation: 'fast' is not one of: incremental, powf, pow, "
         "optical-depth"},
        {"{" + kDensity + R"(, "render": {"estimator": "null"}})",
         "scene.json: render.estimator: 'null' is not one of: march, adaptive, ratio, delta"},
        {"{" + kDensity + R"(, "render": {"step_depth": 0}})",
         "scene.json: render.step_depth: must be between"},
        {"{" + kDensity + R"(, "render": {"jitter": 1}})",
         "scene.json: render.jitter: expected true or false"},
    };
    for (const Case& c : cases) {
        const std::string error = errorOf(c.text);
        EXPECT_EQ(error.rfind(c.message, 0), 0u)
            << "scene: " << c.text << "\n  got: " << error << "\n  want: " << c.message;
    }
}

TEST(Scene, EmissionIsAColourATemperatureOrAClearError)
{
    const auto medium = [&](const std::string& m) {
        return "{" + kDensity + R"(, "medium": )" + m + "}";
    };
    Scene s = parseScene(medium(R"({"sigma_a": 1, "emission": [1, 0.5, 0.25]})"), "scene.json");
    EXPECT_EQ(s.job.medium.emission.y, 0.5f);
    EXPECT_TRUE(s.job.medium.emits());
    s = parseScene(medium(R"({"sigma_a": 1, "emission": {"temperature": 1500, "intensity": 4}})"),
                   "scene.json");
    const Vec3 fire = blackbodyColor(1500) * 4.0f;
    EXPECT_NEAR(s.job.medium.emission.x, fire.x, 1e-5f * fire.x);
    EXPECT_NEAR(s.job.medium.emission.z, fire.z, 1e-5f);
    s = parseScene(medium(R"({"sigma_a": 1, "emission": {"color": 2, "intensity": 0.5}})"),
                   "scene.json");
    EXPECT_EQ(s.job.medium.emission.x, 1.0f);
    EXPECT_FALSE(parseScene(medium(R"({"sigma_a": 1})"), "scene.json").job.medium.emits());

    EXPECT_EQ(errorOf(medium(R"({"sigma_a": 0, "emission": 1})")),
              "scene.json: medium.emission: an emitting medium needs absorption (sigma_a > 0 "
              "where it emits): absorbing media emit");
    EXPECT_EQ(errorOf(medium(R"({"sigma_a": 1, "emission": {"temperature": 20}})")),
              "scene.json: medium.emission.temperature: must be between 500 and 100000");
    EXPECT_EQ(errorOf(medium(R"({"sigma_a": 1, "emission": {"color": 1, "temperature": 900}})")),
              "scene.json: medium.emission: give a color or a temperature, not both");
    EXPECT_EQ(errorOf(medium(R"({"sigma_a": 1, "emission": {"colour": 1}})")),
              "scene.json: medium.emission.colour: unknown key");
    EXPECT_EQ(errorOf(medium(R"({"sigma_a": 1, "emission": -1})")),
              "scene.json: medium.emission: must be between 0 and 1e+12");
}

/// An emission field times a colour, and a temperature field with its blackbody table.
TEST(Scene, EmissionFieldsAndTemperatureFields)
{
    const auto medium = [&](const std::string& m) {
        return "{" + kDensity + R"(, "medium": {"sigma_a": 1, "emission": )" + m + "}}";
    };
    const std::string sphere = R"({"type": "sphere", "radius": 1, "density": 2})";
    Scene s =
        parseScene(medium(R"({"field": )" + sphere + R"(, "color": [1, 0.5, 0], "intensity": 3})"),
                   "scene.json");
    EXPECT_EQ(s.job.emitter.map, EmissionMap::Field);
    EXPECT_EQ(s.job.emitter.source.field.kind, FieldKind::ConstantSphere);
    EXPECT_EQ(s.job.medium.emission.y, 1.5f);
    s = parseScene(medium(R"({"temperature": {"field": )" + sphere +
                          R"(, "scale": 1000, "offset": 300}, "intensity": 2})"),
                   "scene.json");
    EXPECT_EQ(s.job.emitter.map, EmissionMap::Temperature);
    EXPECT_EQ(s.job.emitter.hottest, 2300.0f);
    EXPECT_EQ(s.job.emitter.blackbody.size(), 256u);
    EXPECT_EQ(s.job.medium.emission.x, 2.0f);
    EXPECT_EQ(parseScene(medium("1"), "scene.json").job.emitter.map, EmissionMap::Uniform);

    EXPECT_EQ(
        errorOf(medium(R"({"temperature": {"field": )" + sphere + R"(, "scale": 100}})")),
        "scene.json: medium.emission.temperature: the temperature field's hottest point "
        "(offset + scale * its largest value) must be between 500 and 100000 K (it is 200 K)");
    EXPECT_EQ(errorOf(medium(R"({"temperature": {"scale": 100}})")),
              "scene.json: medium.emission.temperature: missing key 'field' (a procedural field) "
              "or 'grid'");
    EXPECT_EQ(errorOf(medium(R"({"temperature": {"field": )" + sphere + "}}")),
              "scene.json: medium.emission.temperature: missing key 'scale'");
    EXPECT_EQ(errorOf(medium(R"({"field": {"type": "cube"}})"))
                  .rfind("scene.json: medium.emission.field.type: ", 0),
              0u);
    EXPECT_EQ(errorOf(medium(R"({"field": )" + sphere + R"(, "temperature": 900})")),
              "scene.json: medium.emission.temperature: unknown key");
}

/// A temperature or emission grid: by default from the density's grid file, else from "file".
TEST(Scene, EmissionGridsComeFromTheDensitysFileOrAnother)
{
    const std::string name = std::string(VDBMARCH_DATA) + "/scenes/emitting.json";
    const auto scene = [&](const std::string& density, const std::string& emission) {
        return R"({"density": )" + density + R"(, "medium": {"sigma_a": 1, "emission": )" +
               emission + "}}";
    };
    const std::string grid = R"({"type": "grid", "file": "../grids/cloud.vdb"})";
    Scene s = parseScene(
        scene(grid, R"({"temperature": {"grid": "density", "scale": 2000, "offset": 100}})"), name);
    EXPECT_EQ(s.job.emitter.map, EmissionMap::Temperature);
    ASSERT_TRUE(s.job.emitter.source.hasGrid);
    EXPECT_EQ(s.job.emitter.hottest, 100.0f + 2000.0f * s.job.emitter.source.grid.maxValue);
    EXPECT_GT(s.job.emitter.source.grid.maxValue, 0.0f);
    s = parseScene(scene(kDensity.substr(kDensity.find(':') + 1),
                         R"({"grid": "density", "file": "../grids/cloud.vdb", "color": 2})"),
                   name);
    EXPECT_EQ(s.job.emitter.map, EmissionMap::Field);
    EXPECT_TRUE(s.job.emitter.source.hasGrid);

    const auto errorIn = [&](const std::string& text) {
        try {
            parseScene(text, name);
        } catch (const SceneError& e) {
            return std::string(e.what());
        }
        return std::string("(no error)");
    };
    EXPECT_EQ(errorIn(scene(grid, R"({"grid": "flame"})"))
                  .rfind(name + ": medium.emission.grid: " + std::string(VDBMARCH_DATA) +
                             "/scenes/../grids/cloud.vdb: ",
                         0),
              0u)
        << errorIn(scene(grid, R"({"grid": "flame"})"));
    EXPECT_EQ(errorIn(scene(kDensity.substr(kDensity.find(':') + 1), R"({"grid": "density"})")),
              name +
                  ": medium.emission.grid: a grid of the density's file needs a grid density "
                  "(or give 'file')");
    EXPECT_EQ(
        errorIn(scene(grid, R"({"grid": "density", "field": {"type": "sphere", "radius": 1}})")),
        name + ": medium.emission: give a field or a grid, not both");
}

/// More than one bounce asks for the path transport.
TEST(Scene, TransportBouncesAndEnvironment)
{
    const auto scene = [&](const std::string& rest) { return "{" + kDensity + ", " + rest + "}"; };
    Scene s = parseScene(scene(R"("render": {"bounces": 8})"), "scene.json");
    EXPECT_EQ(s.job.march.transport, Transport::Path);
    EXPECT_EQ(s.job.march.bounces, 8);
    s = parseScene(scene(R"("render": {"transport": "path"})"), "scene.json");
    EXPECT_EQ(s.job.march.transport, Transport::Path);
    EXPECT_EQ(s.job.march.bounces, 1);
    EXPECT_EQ(parseScene("{" + kDensity + "}", "scene.json").job.march.transport,
              Transport::Single);
    s = parseScene(scene(R"("render": {"bounces": 4}, "environment": {"color": [0.2, 0.4, 1], )"
                         R"("intensity": 2})"),
                   "scene.json");
    EXPECT_EQ(s.job.environment.type, EnvironmentType::Constant);
    EXPECT_EQ(s.job.environment.color.y, 0.8f);
    s = parseScene(scene(R"("render": {"bounces": 4}, "environment": 0.5)"), "scene.json");
    EXPECT_EQ(s.job.environment.color.z, 0.5f);
    EXPECT_EQ(parseScene(scene(R"("environment": 0)"), "scene.json").job.environment.type,
              EnvironmentType::None);

    EXPECT_EQ(errorOf(scene(R"("render": {"transport": "single", "bounces": 3})")),
              "scene.json: render.bounces: the single transport scatters once: use transport path");
    EXPECT_EQ(errorOf(scene(R"("render": {"bounces": 0})")),
              "scene.json: render.bounces: must be between 1 and 1000000");
    EXPECT_EQ(errorOf(scene(R"("render": {"transport": "photons"})"))
                  .rfind("scene.json: render.transport: ", 0),
              0u);
    EXPECT_EQ(errorOf(scene(R"("render": {"bounces": 2}, "environment": [1, -1, 1])")),
              "scene.json: environment[1]: must be between 0 and 1e+12");
}

/// The roulettes default to kDefaultRoulette and kDefaultShadowRoulette where the estimator and
/// transport play them, to 0 where they do not (tracking, path; the octaves' powers of shadow
/// transmittance for the roulette on T); a value given is kept, and the range is checked.
TEST(Scene, RoulettesDefaultWhereTheyArePlayed)
{
    const auto scene = [&](const std::string& render) {
        return parseScene("{" + kDensity + R"(, "render": {)" + render + "}}", "scene.json");
    };
    const auto roulettes = [](const Scene& s) {
        return std::make_pair(s.job.march.roulette, s.job.march.shadowRoulette);
    };
    const auto defaults = std::make_pair(kDefaultRoulette, kDefaultShadowRoulette);
    EXPECT_EQ(roulettes(scene("")), defaults);
    EXPECT_EQ(roulettes(scene(R"("estimator": "adaptive")")), defaults);
    EXPECT_EQ(roulettes(scene(R"("transport": "octaves")")),
              std::make_pair(0.0f, kDefaultShadowRoulette));
    EXPECT_EQ(roulettes(scene(R"("estimator": "ratio")")), std::make_pair(0.0f, 0.0f));
    EXPECT_EQ(roulettes(scene(R"("estimator": "delta")")), std::make_pair(0.0f, 0.0f));
    EXPECT_EQ(roulettes(scene(R"("bounces": 4)")), std::make_pair(0.0f, 0.0f));
    EXPECT_EQ(roulettes(scene(R"("roulette": 0, "shadow_roulette": 0.3)")),
              std::make_pair(0.0f, 0.3f));
    EXPECT_EQ(roulettes(scene(R"("roulette": 0.25)")),
              std::make_pair(0.25f, kDefaultShadowRoulette));
    EXPECT_EQ(errorOf("{" + kDensity + R"(, "render": {"shadow_roulette": 1}})"),
              "scene.json: render.shadow_roulette: must be between 0 and 0.999");
}

/// The environment's forms: a constant (any transport), a gradient sky, a lat-long EXR map
/// beside the scene; maps that are not lat-long, or not EXR, are refused naming the file.
TEST(Scene, EnvironmentForms)
{
    const auto scene = [&](const std::string& env) {
        return "{" + kDensity + R"(, "environment": )" + env + "}";
    };
    Scene s = parseScene(scene(R"({"color": 1, "samples": 4})"), "scene.json");
    EXPECT_EQ(s.job.environment.type, EnvironmentType::Constant);
    EXPECT_EQ(s.job.environment.samples, 4);
    EXPECT_EQ(s.job.sources(), 4);  // single scattering gathers it
    s = parseScene(scene(R"({"gradient": {"zenith": [0.2, 0.4, 1], "horizon": 1}, )"
                         R"("intensity": 0.5})"),
                   "scene.json");
    EXPECT_EQ(s.job.environment.type, EnvironmentType::Gradient);
    EXPECT_EQ(s.job.environment.color.z, 0.5f);
    EXPECT_EQ(s.job.environment.horizon.x, 0.5f);

    const std::string dir = ::testing::TempDir() + "/vdbm_env";
    std::filesystem::create_directories(dir);
    Image map;
    map.width = 8;
    map.height = 4;
    map.rgba.assign(8 * 4 * 4, 0.25f);
    map.rgba[(1 * 8 + 2) * 4 + 1] = 9.0f;
    writeExr(dir + "/sky.exr", map);
    s = parseScene(scene(R"({"map": "sky.exr", "rotation": 90, "intensity": 2})"),
                   dir + "/scene.json");
    const EnvironmentSpec& env = s.job.environment;
    EXPECT_EQ(env.type, EnvironmentType::Map);
    ASSERT_EQ(env.width, 8);
    EXPECT_EQ(env.texels[1 * 8 + 2].y, 18.0f);
    EXPECT_EQ(env.rotationDegrees, 90.0f);
    EXPECT_EQ(env.rowCdf.back(), 1.0f);

    map.width = 4;  // square: not lat-long
    map.rgba.resize(4 * 4 * 4);
    writeExr(dir + "/square.exr", map);
    EXPECT_EQ(errorOf(scene(R"({"map": "square.exr"})"), dir + "/scene.json"),
              dir + "/scene.json: environment.map: " + dir +
                  "/square.exr: a lat-long environment map is twice as wide as it is high "
                  "(this one is 4x4)");
    {
        // A cube map of the right shape for a lat-long one: its header says which it is.
        Imf::Header header(8, 4);
        Imf::addEnvmap(header, Imf::ENVMAP_CUBE);
        std::vector<Imf::Rgba> pixels(8 * 4, Imf::Rgba(1.0f, 1.0f, 1.0f, 1.0f));
        Imf::RgbaOutputFile file((dir + "/cube.exr").c_str(), header, Imf::WRITE_RGB);
        file.setFrameBuffer(pixels.data(), 1, 8);
        file.writePixels(4);
    }
    EXPECT_EQ(errorOf(scene(R"({"map": "cube.exr"})"), dir + "/scene.json"),
              dir + "/scene.json: environment.map: " + dir +
                  "/cube.exr: cannot read the environment map: a cube map; the environment "
                  "takes a lat-long map");
    writeTextFile(dir + "/broken.exr", "not an EXR at all");
    const std::string broken = errorOf(scene(R"({"map": "broken.exr"})"), dir + "/scene.json");
    EXPECT_EQ(broken.rfind(dir + "/scene.json: environment.map: " + dir +
                               "/broken.exr: cannot read the environment map: ",
                           0),
              0u)
        << broken;
    EXPECT_NE(errorOf(scene(R"({"map": "missing.exr"})"), dir + "/scene.json").find("missing.exr"),
              std::string::npos);
    EXPECT_EQ(errorOf(scene(R"({"gradient": {"zenith": 1}})")),
              "scene.json: environment.gradient: give the colours at the zenith and at the "
              "horizon");
    EXPECT_EQ(errorOf(scene(R"({"color": 1, "rotation": 4})")),
              "scene.json: environment.rotation: turns a map only");
    EXPECT_EQ(errorOf(scene(R"({"color": 1, "map": "sky.exr"})")),
              "scene.json: environment: give one of color (or temperature), gradient and map");
    EXPECT_EQ(errorOf(scene(R"({"color": 1, "samples": 0})")),
              "scene.json: environment.samples: must be between 1 and 1024");
}

TEST(Scene, MissingFileIsNamed)
{
    try {
        loadScene("/nonexistent/scene.json");
        FAIL() << "no error";
    } catch (const SceneError& e) {
        EXPECT_STREQ(e.what(), "/nonexistent/scene.json: cannot open the file");
    }
}

TEST(Scene, BundledScenesParse)
{
    for (const char* name : {"cloud.json", "cutout.json", "fog.json", "cloud_grid.json",
                             "cloud_grid_grey.json", "fireball.json", "fire_grid.json"}) {
        const std::string path = std::string(VDBMARCH_DATA) + "/scenes/" + name;
        EXPECT_NO_THROW(loadScene(path)) << path;
    }
}

// "bounds": a mesh relative to the scene file, its transform, and the closed-mesh rule.
TEST(Scene, MeshBoundsAreReadAndChecked)
{
    namespace fs = std::filesystem;
    const fs::path dir = fs::temp_directory_path() / "vdbmarch_scene_bounds";
    fs::create_directories(dir / "meshes");
    // A closed unit cube and the same cube with one face missing.
    const char* cube =
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
        "f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 4 8 7 3\nf 1 5 8 4\n";
    std::ofstream(dir / "meshes/open.obj") << cube;
    std::ofstream(dir / "meshes/cube.obj") << cube << "f 2 3 7 6\n";
    const auto scene = [&](const std::string& bounds) {
        std::ofstream(dir / "s.json")
            << R"({"density": {"type": "box", "min": [-2,-2,-2], "max": [2,2,2]}, "bounds": )"
            << bounds << "}";
        return (dir / "s.json").string();
    };
    const auto error = [&](const std::string& bounds) {
        try {
            loadScene(scene(bounds));
        } catch (const SceneError& e) {
            return std::string(e.what());
        }
        return std::string("no error");
    };
    const Scene s = loadScene(
        scene(R"({"mesh": "meshes/cube.obj", "transform": {"scale": 2, "translate": [1, 0, 0]}})"));
    ASSERT_TRUE(s.density.hasBounds);
    EXPECT_EQ(s.meshReport.triangles, 12u);
    EXPECT_TRUE(s.meshReport.closed());
    EXPECT_NEAR(s.density.bounds.box.lo.x, 1.0f, 1e-5f);
    EXPECT_NEAR(s.density.bounds.box.hi.x, 3.0f, 1e-5f);
    EXPECT_TRUE(s.warnings.empty());

    EXPECT_NE(error(R"({"mesh": "meshes/open.obj"})").find("not closed (4 boundary edges"),
              std::string::npos)
        << error(R"({"mesh": "meshes/open.obj"})");
    const Scene p = loadScene(scene(R"({"mesh": "meshes/open.obj", "parity": true})"));
    ASSERT_EQ(p.warnings.size(), 1u);
    EXPECT_NE(p.warnings[0].find("crossing parity"), std::string::npos);
    EXPECT_NE(error(R"({"mesh": "meshes/none.obj"})").find("s.json: bounds.mesh: "),
              std::string::npos);
    EXPECT_NE(error(R"({"mesh": "meshes/none.obj"})").find("none.obj: cannot open the file"),
              std::string::npos);
    EXPECT_NE(error(R"({"mesh": "meshes/cube.obj", "transform": {"scale": 0}})").find("singular"),
              std::string::npos);
    EXPECT_NE(
        error(R"({"mesh": "meshes/cube.obj", "transform": {"matrix": [1, 2]}})").find("12 or 16"),
        std::string::npos);
    EXPECT_NE(
        error(R"({"mesh": "meshes/cube.obj", "colour": 1})").find("bounds.colour: unknown key"),
        std::string::npos);
    EXPECT_NE(error(R"({"transform": {}})").find("missing key 'mesh'"), std::string::npos);
}

// The data/ scene of a noise cloud shaped by a scanned mesh loads, and the mesh is closed.
TEST(Scene, DuckCloudSceneLoads)
{
    const Scene s = loadScene(std::string(VDBMARCH_DATA) + "/scenes/duck_cloud.json");
    EXPECT_TRUE(s.density.hasBounds);
    EXPECT_GT(s.meshReport.triangles, 4000u);
    EXPECT_TRUE(s.meshReport.closed());
}

}  // namespace
}  // namespace vdbm
