// NanoVDB files are read in this process (no isolated reader): any bytes load, or are refused
// with a VolumeError; no other exception, no crash, no read out of bounds.
#include "fuzz/fuzz_input.h"
#include "volume/volume.h"

#include <cstdint>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    const std::string path = vdbm::writeFuzzInput(data, size, "nvdb");
    try {
        const auto grid = vdbm::loadGrid(path);
        vdbm::makeGridField(*grid, 1.0f, true);
    } catch (const vdbm::VolumeError&) {
    }
    return 0;
}
