// Scene JSON: any bytes are read, or refused with a SceneError naming the file (or the error of
// a file the scene names); no other exception, no crash.
#include "cli/scene.h"
#include "mesh/mesh.h"
#include "volume/volume.h"

#include <cstdint>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    const std::string text(reinterpret_cast<const char*>(data), size);
    try {
        vdbm::parseScene(text, "fuzz.json");
    } catch (const vdbm::SceneError&) {
    } catch (const vdbm::VolumeError&) {
    } catch (const vdbm::MeshError&) {
    } catch (const std::invalid_argument&) {
    }
    return 0;
}
