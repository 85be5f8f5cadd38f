#include "cli/outputs.h"

#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <climits>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <mutex>

namespace vdbm {

namespace fs = std::filesystem;

namespace {

/// The temporaries that exist now, for the signal handler: fixed storage, because a handler
/// may only touch memory that nothing allocates or frees under it.
constexpr int kSlots = 64;
char gTemporaries[kSlots][PATH_MAX];
std::atomic<bool> gInUse[kSlots];
pid_t gOwners[kSlots];  ///< the process that made each (a forked child inherits the list)

extern "C" void removeTemporariesAndDie(int sig)
{
    const pid_t self = ::getpid();
    for (int i = 0; i < kSlots; ++i)
        if (gInUse[i].load() && gOwners[i] == self) ::unlink(gTemporaries[i]);
    ::signal(sig, SIG_DFL);
    ::raise(sig);
}

void installHandlers()
{
    static std::once_flag once;
    std::call_once(once, [] {
        for (int sig : {SIGINT, SIGTERM, SIGHUP}) {
            struct sigaction old {};
            // A signal the caller ignores (nohup) stays ignored.
            if (::sigaction(sig, nullptr, &old) == 0 && old.sa_handler == SIG_IGN) continue;
            struct sigaction sa {};
            sa.sa_handler = removeTemporariesAndDie;
            sigemptyset(&sa.sa_mask);
            ::sigaction(sig, &sa, nullptr);
        }
    });
}

int registerTemporary(const std::string& path)
{
    installHandlers();
    if (path.size() >= PATH_MAX) return -1;
    for (int i = 0; i < kSlots; ++i) {
        bool expected = false;
        if (gInUse[i].load() || !gInUse[i].compare_exchange_strong(expected, true)) continue;
        // Until the copy ends the handler may see the slot's old name (published or removed:
        // gone) or part of the new one (a file that does not exist yet).
        std::memcpy(gTemporaries[i], path.c_str(), path.size() + 1);
        gOwners[i] = ::getpid();
        return i;
    }
    return -1;  // more than kSlots files at once: these go without the handler's cleanup
}

void unregisterTemporary(int slot)
{
    if (slot >= 0) gInUse[slot].store(false);
}

/// Temporary name beside `path` with the same extension: `.NAME.tmpPID.EXT`.
std::string temporaryPathFor(const std::string& path)
{
    const fs::path p(path);
    const fs::path tmp = p.parent_path() / ("." + p.stem().string() + ".tmp" +
                                            std::to_string(::getpid()) + p.extension().string());
    return tmp.string();
}

/// Removes the temporaries of `path` that earlier runs, killed before they could clean up,
/// left: `.NAME.tmpPID.EXT` where no process PID exists.
void removeStaleTemporaries(const fs::path& path)
{
    const std::string prefix = "." + path.stem().string() + ".tmp", ext = path.extension().string();
    const fs::path folder = path.parent_path().empty() ? fs::path(".") : path.parent_path();
    std::error_code ec;
    for (fs::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec)) {
        const std::string name = it->path().filename().string();
        if (name.size() <= prefix.size() + ext.size() || name.compare(0, prefix.size(), prefix) ||
            name.compare(name.size() - ext.size(), ext.size(), ext))
            continue;
        const std::string digits =
            name.substr(prefix.size(), name.size() - prefix.size() - ext.size());
        if (digits.empty() || digits.size() > 9 ||
            digits.find_first_not_of("0123456789") != std::string::npos)
            continue;
        const pid_t pid = pid_t(std::stol(digits));
        if (pid != ::getpid() && ::kill(pid, 0) != 0 && errno == ESRCH) {
            std::error_code ignored;
            fs::remove(it->path(), ignored);
        }
    }
}

}  // namespace

OutputFiles::~OutputFiles()
{
    for (File& f : mFiles) discard(f);
}

void OutputFiles::discard(File& file)
{
    if (file.temporary.empty()) return;
    std::remove(file.temporary.c_str());
    unregisterTemporary(file.slot);
    file.temporary.clear();
    file.slot = -1;
}

void OutputFiles::add(const std::string& path, const std::string& option)
{
    if (path.empty())
        throw OutputError((option.empty() ? std::string("output") : option) +
                          ": the file name is empty");
    const fs::path p(path);
    const auto refuse = [&](const std::string& why) { throw OutputError(path + ": " + why); };
    std::error_code ec;
    if (fs::is_directory(p, ec)) refuse("is a folder, not a file");
    if (p.filename().empty() || p.filename() == "." || p.filename() == "..")
        refuse("names a folder, not a file");
    const fs::path folder = p.parent_path().empty() ? fs::path(".") : p.parent_path();
    if (!fs::is_directory(folder, ec)) refuse("folder " + folder.string() + " does not exist");
    if (::access(folder.c_str(), W_OK | X_OK) != 0)
        refuse("folder " + folder.string() + " cannot be written (" + std::strerror(errno) + ")");
    for (const File& f : mFiles) {
        std::error_code e1;
        if (f.path == path || fs::weakly_canonical(f.path, e1) == fs::weakly_canonical(p, ec))
            refuse("given for two outputs");
    }
    removeStaleTemporaries(p);
    mFiles.push_back({path, {}, -1});
}

void OutputFiles::write(const std::string& path,
                        const std::function<void(const std::string&)>& write)
{
    File* file = nullptr;
    for (File& f : mFiles)
        if (f.path == path) file = &f;
    if (!file) throw std::logic_error(path + ": written but never added to the run's outputs");
    discard(*file);
    file->temporary = temporaryPathFor(path);
    file->slot = registerTemporary(file->temporary);
    try {
        write(file->temporary);
    } catch (const std::exception& e) {
        // The writer names the file it was given: say the target's name instead.
        std::string why = e.what();
        const std::string named = file->temporary + ": ";
        if (why.compare(0, named.size(), named) == 0) why.erase(0, named.size());
        discard(*file);
        throw OutputError(path + ": " + why);
    }
}

void OutputFiles::publish()
{
    for (File& f : mFiles)
        if (f.temporary.empty())
            throw std::logic_error(f.path + ": published before it was written");
    for (File& f : mFiles) {
        if (std::rename(f.temporary.c_str(), f.path.c_str()) != 0) {
            const std::string why = std::strerror(errno);
            throw OutputError(f.path + ": cannot write: " + why);
        }
        unregisterTemporary(f.slot);
        f.temporary.clear();
        f.slot = -1;
    }
}

}  // namespace vdbm
