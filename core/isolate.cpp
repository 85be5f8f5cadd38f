#include "core/isolate.h"

#include <fcntl.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <new>

namespace vdbm {
namespace {

/// A request's fixed part; the reader's name and its argument follow it in the same message,
/// and the write end of the pipe for the answer (and the caller's answer file, if any) ride
/// along as SCM_RIGHTS.
struct Request {
    uint32_t nameBytes, argumentBytes, seconds;
    uint64_t extraBytes;
};
constexpr size_t kMaxRequest = 1 << 16;  ///< a message of a SOCK_SEQPACKET socket, with a path

std::map<std::string, IsolatedReader>& readers()
{
    static std::map<std::string, IsolatedReader> named;
    return named;
}

std::mutex gMutex;     ///< one request at a time on the service's socket
int gSocket = -1;      ///< this process's end of the service's socket
pid_t gOwner = -1;     ///< the process that started the service (a fork starts its own)
pid_t gService = -1;   ///< the service, reaped when it is started again
int gAnswerFile = -1;  ///< in a child: the caller's answer file

void writeAll(int fd, const std::string& bytes)
{
    size_t off = 0;
    while (off < bytes.size()) {
        const ssize_t n = ::write(fd, bytes.data() + off, bytes.size() - off);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) return;
        off += size_t(n);
    }
}

/// The child: limits, then the reader; its answer goes to `out` as "D..." or "E...", and what it
/// writes to `file` (-1: none) to the caller's answer file.
[[noreturn]] void runReader(IsolatedReader reader, const std::string& argument, uint64_t extraBytes,
                            unsigned seconds, int out, int file)
{
    gAnswerFile = file;
    // Heap-corruption reports and library asserts would only repeat what the parent says.
    const int devnull = ::open("/dev/null", O_WRONLY);
    if (devnull >= 0) ::dup2(devnull, 2), ::dup2(devnull, 1);
    unsigned long long mappedPages = 0;
    if (FILE* statm = std::fopen("/proc/self/statm", "r")) {
        if (std::fscanf(statm, "%llu", &mappedPages) != 1) mappedPages = 0;
        std::fclose(statm);
    }
    // What the child maps already counts: a sanitizer's shadow memory is terabytes.
    const rlim_t limit = rlim_t(mappedPages) * rlim_t(::sysconf(_SC_PAGESIZE)) + rlim_t(extraBytes);
    const struct rlimit as {
        limit, limit
    };
    ::setrlimit(RLIMIT_AS, &as);
    // The child dies of its faults and of its timer as the defaults have it, whatever
    // handlers the parent installed (a fuzzer's SIGALRM handler ignored the timer).
    for (int sig :
         {SIGALRM, SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT, SIGINT, SIGTERM, SIGHUP, SIGPIPE})
        ::signal(sig, SIG_DFL);
    ::alarm(seconds);
    std::string msg;
    try {
        msg = "D" + reader(argument);
    } catch (const std::bad_alloc&) {
        msg = "Eran out of memory (an impossible size was read)";
    } catch (const std::exception& e) {
        msg = std::string("E") + e.what();
    } catch (...) {
        msg = "Eunreadable file";
    }
    writeAll(out, msg);
    ::_exit(0);
}

/// The service: for each request, a child runs the reader and the child's wait status goes
/// back. It ends when the process that started it closes its end or exits.
[[noreturn]] void serve(int sock)
{
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    // Only the socket stays open: a copy of another file's descriptor (a pipe's write end)
    // would keep it from ending where its owner closes it.
    if (sock != 3) ::dup2(sock, 3), sock = 3;
    ::close_range(4, ~0u, 0);
    // A terminal's Ctrl-C reaches the whole process group; the parent decides what it means.
    for (int sig : {SIGINT, SIGTERM, SIGHUP, SIGPIPE}) ::signal(sig, SIG_IGN);
    for (;;) {
        char buf[kMaxRequest];
        iovec iov{buf, sizeof buf};
        alignas(cmsghdr) char control[CMSG_SPACE(2 * sizeof(int))];
        msghdr msg{};
        msg.msg_iov = &iov;
        msg.msg_iovlen = 1;
        msg.msg_control = control;
        msg.msg_controllen = sizeof control;
        const ssize_t n = ::recvmsg(sock, &msg, MSG_CMSG_CLOEXEC);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) ::_exit(0);
        int passed[2] = {-1, -1};  // the answer's pipe, the answer file
        for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c; c = CMSG_NXTHDR(&msg, c))
            if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SCM_RIGHTS)
                std::memcpy(passed, CMSG_DATA(c),
                            std::min(sizeof passed, size_t(c->cmsg_len - CMSG_LEN(0))));
        const int out = passed[0], file = passed[1];
        Request r{};
        int32_t status = -1;
        if (size_t(n) >= sizeof r) std::memcpy(&r, buf, sizeof r);
        if (out >= 0 && size_t(n) == sizeof r + r.nameBytes + r.argumentBytes) {
            const std::string name(buf + sizeof r, r.nameBytes);
            const std::string argument(buf + sizeof r + r.nameBytes, r.argumentBytes);
            const auto found = readers().find(name);
            if (found == readers().end()) {
                writeAll(out, "Eno reader named '" + name + "' in this program");
                status = 0;
            } else {
                const pid_t child = ::fork();
                if (child == 0) {
                    ::close(sock);
                    runReader(found->second, argument, r.extraBytes, r.seconds, out, file);
                }
                int ws = 0;
                if (child > 0)
                    while (::waitpid(child, &ws, 0) < 0 && errno == EINTR) {
                    }
                status = child > 0 ? ws : -1;
            }
        }
        if (out >= 0) ::close(out);
        if (file >= 0) ::close(file);
        if (::send(sock, &status, sizeof status, MSG_NOSIGNAL) != ssize_t(sizeof status))
            ::_exit(0);
    }
}

/// Waits (up to 200 ms) until every other thread of this process sleeps. Libraries start
/// threads before main() (OpenVDB's logging starts four), and one still starting may hold an
/// allocator lock that a fork would copy held: under AddressSanitizer one service in twenty
/// forked so waited for good at its first allocation. A thread that sleeps holds no such lock.
void waitForOtherThreadsToSleep()
{
    const pid_t self = pid_t(::syscall(SYS_gettid));
    for (int tries = 0; tries < 200; ++tries) {
        bool quiet = true;
        std::error_code ec;
        for (const auto& task : std::filesystem::directory_iterator("/proc/self/task", ec)) {
            const std::string tid = task.path().filename().string();
            if (tid == std::to_string(self)) continue;
            std::ifstream stat(task.path() / "stat");
            std::string line;
            std::getline(stat, line);
            // "tid (comm) S ...": the state follows the last ')'.
            const size_t close = line.rfind(')');
            if (close != std::string::npos && close + 2 < line.size() && line[close + 2] != 'S')
                quiet = false;
        }
        if (quiet) return;
        ::usleep(1000);
    }
}

/// Starts the service; gMutex held.
bool startLocked()
{
    if (gSocket >= 0 && gOwner == ::getpid()) return true;
    if (gSocket >= 0) ::close(gSocket);  // a fork's copy of its parent's end
    if (gSocket < 0 && gService > 0 && gOwner == ::getpid()) ::waitpid(gService, nullptr, WNOHANG);
    gSocket = -1;
    int fds[2];
    if (::socketpair(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC, 0, fds) != 0) return false;
    waitForOtherThreadsToSleep();
    std::fflush(nullptr);
    const pid_t pid = ::fork();
    if (pid < 0) {
        ::close(fds[0]);
        ::close(fds[1]);
        return false;
    }
    if (pid == 0) {
        ::close(fds[0]);
        serve(fds[1]);
    }
    ::close(fds[1]);
    gSocket = fds[0];
    gOwner = ::getpid();
    gService = pid;
    return true;
}

/// Sends one request with `out` and `file` (where >= 0); false where the service is gone.
bool sendRequest(const std::string& name, const std::string& argument, uint64_t extraBytes,
                 unsigned seconds, int out, int file)
{
    const int passed[2] = {out, file};
    const size_t count = file >= 0 ? 2 : 1;
    const Request r{uint32_t(name.size()), uint32_t(argument.size()), seconds, extraBytes};
    std::string bytes(reinterpret_cast<const char*>(&r), sizeof r);
    bytes += name;
    bytes += argument;
    iovec iov{bytes.data(), bytes.size()};
    alignas(cmsghdr) char control[CMSG_SPACE(2 * sizeof(int))] = {};
    msghdr msg{};
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control;
    msg.msg_controllen = CMSG_SPACE(count * sizeof(int));
    cmsghdr* c = CMSG_FIRSTHDR(&msg);
    c->cmsg_level = SOL_SOCKET;
    c->cmsg_type = SCM_RIGHTS;
    c->cmsg_len = CMSG_LEN(count * sizeof(int));
    std::memcpy(CMSG_DATA(c), passed, count * sizeof(int));
    ssize_t n;
    while ((n = ::sendmsg(gSocket, &msg, MSG_NOSIGNAL)) < 0 && errno == EINTR) {
    }
    return n == ssize_t(bytes.size());
}

/// The reader's answer from the service: what the child wrote to the pipe, and its wait status.
IsolatedResult askService(const char* name, const std::string& argument, uint64_t extraBytes,
                          unsigned seconds, int answerFile)
{
    IsolatedResult result;
    int fds[2] = {-1, -1};
    // A service that is gone (killed from outside) is started again, once. The pipe is made
    // after the service's fork, so that the service holds no copy of its write end.
    bool sent = false;
    for (int attempt = 0; attempt < 2 && !sent; ++attempt) {
        if (!startLocked()) break;
        if (::pipe2(fds, O_CLOEXEC) != 0) {
            result.error = std::string("cannot read: pipe: ") + std::strerror(errno);
            return result;
        }
        sent = sendRequest(name, argument, extraBytes, seconds, fds[1], answerFile);
        ::close(fds[1]);
        if (!sent) {
            ::close(fds[0]);
            ::close(gSocket);
            gSocket = -1;
        }
    }
    if (!sent) {
        result.error =
            std::string("cannot read: the reader service did not start: ") + std::strerror(errno);
        return result;
    }
    std::string data;
    char buf[1 << 16];
    for (;;) {
        const ssize_t n = ::read(fds[0], buf, sizeof buf);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) break;
        data.append(buf, size_t(n));
    }
    ::close(fds[0]);
    int32_t status = -1;
    ssize_t n;
    while ((n = ::recv(gSocket, &status, sizeof status, 0)) < 0 && errno == EINTR) {
    }
    if (n != ssize_t(sizeof status) || status == -1) {
        ::close(gSocket);
        gSocket = -1;
        result.error = "the reader was killed from outside (its service stopped)";
        result.death = IsolatedResult::Death::FromOutside;
        return result;
    }
    if (WIFSIGNALED(status)) {
        // Only its own timer and a fault inside it speak of the file; another signal came from
        // outside (a user, or the kernel's out-of-memory killer for SIGKILL).
        const int sig = WTERMSIG(status);
        const bool fault =
            sig == SIGSEGV || sig == SIGBUS || sig == SIGFPE || sig == SIGILL || sig == SIGABRT;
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

}  // namespace

bool registerIsolatedReader(const char* name, IsolatedReader reader)
{
    readers()[name] = reader;
    return true;
}

void startIsolatedReaders()
{
    std::lock_guard<std::mutex> lock(gMutex);
    startLocked();
}

IsolatedResult runIsolated(const char* name, const std::string& argument, uint64_t extraBytes,
                           unsigned seconds, int answerFile)
{
    if (sizeof(Request) + std::strlen(name) + argument.size() > kMaxRequest) {
        IsolatedResult result;
        result.error = "cannot read: the file's name is too long";
        return result;
    }
    std::lock_guard<std::mutex> lock(gMutex);
    return askService(name, argument, extraBytes, seconds, answerFile);
}

int isolatedAnswerFile() { return gAnswerFile; }

}  // namespace vdbm
