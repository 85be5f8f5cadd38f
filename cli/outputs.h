// The files one run writes, published together or not at all.
#pragma once

#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

namespace vdbm {

class OutputError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

/// The files of one run. Each is checked when it is added, before any work; each is written to
/// a temporary file beside its target, and publish() renames them all into place once every
/// one was written. A run that throws, or that SIGINT, SIGTERM or SIGHUP stops, leaves neither
/// outputs nor temporaries behind. A run killed outright (SIGKILL) leaves its temporaries,
/// named `.NAME.tmpPID.EXT`; the next run that writes NAME.EXT removes those whose process is
/// gone.
class OutputFiles {
public:
    OutputFiles() = default;
    OutputFiles(const OutputFiles&) = delete;
    OutputFiles& operator=(const OutputFiles&) = delete;
    ~OutputFiles();

    /// Adds `path` and throws OutputError, naming it (or `option` for an empty name), where it
    /// cannot be written: an empty name, a folder, a folder that does not exist or cannot be
    /// written, or a file already added.
    void add(const std::string& path, const std::string& option = {});

    /// Writes the added `path`: `write` gets the temporary file's name and throws on failure;
    /// the failure is rethrown as OutputError naming `path`.
    void write(const std::string& path, const std::function<void(const std::string&)>& write);

    /// Renames every temporary onto its target. Renames within a folder do not fail for want
    /// of space; where one fails all the same, the targets renamed before it stay.
    void publish();

private:
    struct File {
        std::string path, temporary;
        int slot = -1;  ///< its place in the signal handler's list while the temporary exists
    };
    std::vector<File> mFiles;
    void discard(File& file);
};

}  // namespace vdbm
