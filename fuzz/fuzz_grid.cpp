// Grid files, built twice: with VDBM_FUZZ_EXTENSION "nvdb", NanoVDB files, read in this process
// (no isolated reader); with "vdb", OpenVDB files, validated by a parse in an isolated child,
// then read here. Any bytes load or are refused with a VolumeError; a crash of the child is
// contained, one of this process is not.
#include "fuzz/fuzz_input.h"
#include "volume/volume.h"

#include <cstdint>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    const std::string path = vdbm::writeFuzzInput(data, size, VDBM_FUZZ_EXTENSION);
    try {
        const auto grid = vdbm::loadGrid(path);
        vdbm::makeGridField(*grid, 1.0f, true);
    } catch (const vdbm::VolumeError&) {
    }
    return 0;
}
