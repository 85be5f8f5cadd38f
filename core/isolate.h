// Running a parser of untrusted files where its crash, hang or unbounded allocation cannot take
// the process with it: a forked child under an address-space and time limit.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

namespace vdbm {

struct IsolatedResult {
    bool ok = false;
    std::string data;   ///< what `work` returned (ok)
    std::string error;  ///< why not (!ok): the child's exception text, or how it died
    /// How a child that gave no answer ended: of the file (a fault, its timer, no answer) or of
    /// a signal from outside (a user, the kernel's out-of-memory killer).
    enum class Death : uint8_t { None, OfTheFile, FromOutside } death = Death::None;

    /// Why not, for a message naming the file: "corrupt KIND file (the reader crashed ...)",
    /// "not read: the reader was killed from outside (...)", or the child's exception text.
    std::string reason(const char* kind) const
    {
        if (death == Death::FromOutside) return "not read: " + error;
        if (death == Death::OfTheFile)
            return "corrupt " + std::string(kind) + " file (" + error + ")";
        return error;
    }
};

/// Runs `work` in a forked child with `extraBytes` of address space on top of what the process
/// already maps (a CUDA context reserves many GiB before any file is read) and `seconds` of
/// time; returns its string, the message of an exception it threw, or how it died ("the reader
/// did not finish in N s / crashed / was killed from outside (signal N, NAME)"). `work` must do
/// only serial work: forking a threaded process leaves only this thread in the child. The
/// child's stderr goes to /dev/null.
IsolatedResult runIsolated(const std::function<std::string()>& work, uint64_t extraBytes,
                           unsigned seconds);

}  // namespace vdbm
