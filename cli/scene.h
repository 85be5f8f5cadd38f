// Scene files (JSON) into plain render structs. Every error names the file and the key path:
//   scene.json: lights[1].intensity: expected a number
#pragma once

#include "density/field.h"
#include "march/render.h"

#include <nlohmann/json_fwd.hpp>

#include <stdexcept>
#include <string>

namespace vdbm {

/// A scene file that cannot be used; what() is "<file>: <key path>: <reason>".
class SceneError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

struct Scene {
    RenderJob job;
    DensitySpec density;
    float exposure = 0.0f;  ///< stops applied to the PNG preview
};

/// Reads and validates a scene file.
Scene loadScene(const std::string& path);

/// Parses a scene from JSON text; `name` is used in error messages.
Scene parseScene(const std::string& text, const std::string& name);

/// Attenuation variant from its name (incremental, powf, pow, optical-depth); throws
/// std::invalid_argument naming the choices.
Attenuation attenuationFromName(const std::string& name);
const char* attenuationName(Attenuation a);

}  // namespace vdbm
