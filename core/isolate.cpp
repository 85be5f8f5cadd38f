#include "core/isolate.h"

#include <fcntl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <exception>
#include <new>

namespace vdbm {

IsolatedResult runIsolated(const std::function<std::string()>& work, uint64_t extraBytes,
                           unsigned seconds)
{
    IsolatedResult result;
    int fds[2];
    if (::pipe(fds) != 0) {
        result.error = std::string("cannot read: pipe: ") + std::strerror(errno);
        return result;
    }
    std::fflush(nullptr);
    const pid_t pid = ::fork();
    if (pid < 0) {
        result.error = std::string("cannot read: fork: ") + std::strerror(errno);
        ::close(fds[0]);
        ::close(fds[1]);
        return result;
    }
    if (pid == 0) {
        ::close(fds[0]);
        // Heap-corruption reports and library asserts would only repeat what the parent says.
        const int devnull = ::open("/dev/null", O_WRONLY);
        if (devnull >= 0) ::dup2(devnull, 2), ::dup2(devnull, 1);
        unsigned long long mappedPages = 0;
        if (FILE* statm = std::fopen("/proc/self/statm", "r")) {
            if (std::fscanf(statm, "%llu", &mappedPages) != 1) mappedPages = 0;
            std::fclose(statm);
        }
        const rlim_t limit =
            rlim_t(mappedPages) * rlim_t(::sysconf(_SC_PAGESIZE)) + rlim_t(extraBytes);
        const struct rlimit as {
            limit, limit
        };
        ::setrlimit(RLIMIT_AS, &as);
        // The child dies of its faults and of its timer as the defaults have it, whatever
        // handlers the parent installed (a fuzzer's SIGALRM handler ignored the timer).
        for (int sig : {SIGALRM, SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT, SIGINT, SIGTERM, SIGHUP})
            ::signal(sig, SIG_DFL);
        ::alarm(seconds);
        std::string msg;
        try {
            msg = "D" + work();
        } catch (const std::bad_alloc&) {
            msg = "Eran out of memory (an impossible size was read)";
        } catch (const std::exception& e) {
            msg = std::string("E") + e.what();
        } catch (...) {
            msg = "Eunreadable file";
        }
        size_t off = 0;
        while (off < msg.size()) {
            const ssize_t n = ::write(fds[1], msg.data() + off, msg.size() - off);
            if (n <= 0) break;
            off += size_t(n);
        }
        ::close(fds[1]);
        ::_exit(0);
    }
    ::close(fds[1]);
    std::string data;
    char buf[1 << 16];
    for (;;) {
        const ssize_t n = ::read(fds[0], buf, sizeof buf);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) break;
        data.append(buf, size_t(n));
    }
    ::close(fds[0]);
    int status = 0;
    while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    }
    if (WIFSIGNALED(status)) {
        // Only its own timer and a fault inside it speak of the file; another signal came from
        // outside (a user, or the kernel's out-of-memory killer for SIGKILL).
        const int sig = WTERMSIG(status);
        const bool fault = sig == SIGSEGV || sig == SIGBUS || sig == SIGFPE || sig == SIGILL ||
                           sig == SIGABRT;
        result.error = sig == SIGALRM
                           ? "the reader did not finish in " + std::to_string(seconds) + " s"
                           : std::string("the reader ") +
                                 (fault ? "crashed" : "was killed from outside") + " (signal " +
                                 std::to_string(sig) + ", " + ::strsignal(sig) + ")";
        result.death = sig == SIGALRM || fault ? IsolatedResult::Death::OfTheFile
                                               : IsolatedResult::Death::FromOutside;
        return result;
    }
    if (data.empty()) {
        result.error = "the reader stopped without an answer";
        result.death = IsolatedResult::Death::OfTheFile;
        return result;
    }
    result.ok = data[0] == 'D';
    (result.ok ? result.data : result.error) = data.substr(1);
    return result;
}

}  // namespace vdbm
