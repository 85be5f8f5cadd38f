// libFuzzer harnesses read files by path, as users' inputs arrive: the fuzzer's bytes are
// written to a file of the process's own, named with the extension the reader dispatches on.
#pragma once

#include "core/isolate.h"

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <stdexcept>
#include <string>

namespace vdbm {

/// Writes `size` bytes to /tmp/vdbmarch-fuzz-PID.EXT and returns its path.
inline std::string writeFuzzInput(const uint8_t* data, size_t size, const char* ext)
{
    const std::string path =
        "/tmp/vdbmarch-fuzz-" + std::to_string(::getpid()) + "." + std::string(ext);
    std::FILE* f = std::fopen(path.c_str(), "wb");
    if (!f) throw std::runtime_error(path + ": cannot write the fuzz input");
    if (size) std::fwrite(data, 1, size, f);
    std::fclose(f);
    return path;
}

}  // namespace vdbm

/// libFuzzer calls this before it starts threads: the time to fork the reader service.
extern "C" int LLVMFuzzerInitialize(int*, char***)
{
    vdbm::startIsolatedReaders();
    return 0;
}
