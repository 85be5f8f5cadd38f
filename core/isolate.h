// Running a parser of untrusted files where its crash, hang or unbounded allocation cannot take
// the process with it: a child under an address-space and time limit. Children are forked by a
// small reader service that was itself forked while the process had one thread: a child forked
// straight from a threaded process inherits whatever locks the other threads held at that
// moment (an allocator's, for one) and can wait on them for good.
#pragma once

#include <cstdint>
#include <string>

namespace vdbm {

struct IsolatedResult {
    bool ok = false;
    std::string data;   ///< what the reader returned (ok)
    std::string error;  ///< why not (!ok): the reader's exception text, or how it died
    /// How a child that gave no answer ended: of the file (a fault, its timer, no answer) or of
    /// a signal from outside (a user, the kernel's out-of-memory killer).
    enum class Death : uint8_t { None, OfTheFile, FromOutside } death = Death::None;

    /// Why not, for a message naming the file: "corrupt KIND file (the reader crashed ...)",
    /// "not read: the reader was killed from outside (...)", or the reader's exception text.
    std::string reason(const char* kind) const
    {
        if (death == Death::FromOutside) return "not read: " + error;
        if (death == Death::OfTheFile)
            return "corrupt " + std::string(kind) + " file (" + error + ")";
        return error;
    }
};

/// A reader run in the child: its answer, or an exception whose text says why not. It may start
/// threads of its own (TBB): the child was forked from the one-threaded service, so it holds no
/// lock another thread took.
using IsolatedReader = std::string (*)(const std::string& argument);

/// Makes `reader` known by `name` to the service; call it at static initialisation (a
/// namespace-scope `const bool`), so that a service forked at the top of main() knows it.
bool registerIsolatedReader(const char* name, IsolatedReader reader);

/// Forks the reader service now. Call it at the top of main(), before anything starts a thread
/// (TBB, CUDA, a sanitizer's allocator); later calls do nothing. Where main() never called it,
/// the first runIsolated starts it, from a process that may by then have threads.
void startIsolatedReaders();

/// Runs the reader named `name` on `argument` in a child with `extraBytes` of address space
/// on top of what the child maps when it starts and `seconds` of time; returns its answer, the
/// text of an exception it threw, or how it died ("the reader did not finish in N s /
/// crashed / was killed from outside (signal N, NAME)"). The child's stdout and stderr go to
/// /dev/null. `answerFile` (>= 0), a file descriptor of the caller's, is handed to the child
/// for answers too large for a string (isolatedAnswerFile). Calls from several threads take
/// turns.
IsolatedResult runIsolated(const char* name, const std::string& argument, uint64_t extraBytes,
                           unsigned seconds, int answerFile = -1);

/// In a reader's child: the caller's answer file (runIsolated's `answerFile`), -1 where none.
int isolatedAnswerFile();

}  // namespace vdbm
