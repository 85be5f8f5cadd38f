#include "cli/distributed.h"

#include "cli/frame.h"
#include "cli/progress.h"

#include <mpi.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace vdbm {

namespace {

constexpr int kTagReport = 1, kTagPayload = 2, kTagGrant = 3;
constexpr int kBandRows = 8;  // a frame's unit of work: this many rows, all of its width

/// A rank's report on the chunk it finished, asking for the next.
struct Report {
    int64_t first = 0, count = 0;     ///< the chunk (count 0: none yet)
    int64_t primary = 0, shadow = 0;  ///< its density samples (a frame's bands)
    int64_t wanted = 1;               ///< units it would take next
    int64_t status = 0;               ///< a Status
    int64_t payloadBytes = 0;         ///< what follows: pixels, or a message
};
enum Status : int64_t { kDone = 0, kRankFailed = 1, kFrameKept = 2, kFrameFailed = 3 };

/// Units [first, first + count) to do next; count 0: no more.
struct Grant {
    int64_t first = 0, count = 0;
};

/// Rank 0's side of the work: units [0, total) handed out in chunks, to the other ranks as
/// their reports come in (serve) and to rank 0's own loop (take). A chunk is what a rank asks
/// for, but at most the units left over the ranks, so that the last ones finish together.
class Dealer {
public:
    Dealer(int64_t total, int ranks) : mTotal(total), mRanks(ranks) {}

    Grant take(int64_t wanted)
    {
        std::lock_guard<std::mutex> lock(mMutex);
        const int64_t left = mStopped ? 0 : mTotal - mNext;
        const int64_t count = std::min(left, std::max<int64_t>(1, std::min(wanted, left / mRanks)));
        const Grant g{mNext, count};
        mNext += count;
        return g;
    }
    /// No chunk is handed out after this (a rank failed).
    void stop()
    {
        std::lock_guard<std::mutex> lock(mMutex);
        mStopped = true;
    }
    /// Answers the other ranks until each has been told there is no more work (or failed);
    /// `received` takes each report, with its payload, as it comes.
    void serve(const std::function<void(int rank, const Report&, std::vector<char>&)>& received)
    {
        int active = mRanks - 1;
        std::vector<char> payload;
        while (active > 0) {
            int ready = 0;
            MPI_Status st;
            MPI_Iprobe(MPI_ANY_SOURCE, kTagReport, MPI_COMM_WORLD, &ready, &st);
            if (!ready) {
                // Polling, not a blocking receive: Open MPI spins in one, taking a core from
                // rank 0's own rendering.
                std::this_thread::sleep_for(std::chrono::microseconds(200));
                continue;
            }
            const int from = st.MPI_SOURCE;
            Report r;
            MPI_Recv(&r, sizeof r, MPI_BYTE, from, kTagReport, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
            payload.resize(size_t(r.payloadBytes));
            if (r.payloadBytes > 0)
                MPI_Recv(payload.data(), int(r.payloadBytes), MPI_BYTE, from, kTagPayload,
                         MPI_COMM_WORLD, MPI_STATUS_IGNORE);
            received(from, r, payload);
            if (r.status == kRankFailed) {
                stop();
                --active;  // it asks for nothing more
                continue;
            }
            const Grant g = take(r.wanted);
            MPI_Send(&g, sizeof g, MPI_BYTE, from, kTagGrant, MPI_COMM_WORLD);
            if (g.count == 0) --active;
        }
    }

private:
    std::mutex mMutex;
    int64_t mTotal, mNext = 0;
    int mRanks;
    bool mStopped = false;
};

/// Another rank's side: sends its report (and payload) to rank 0, returns the next chunk.
Grant ask(const Report& r, const std::vector<char>& payload)
{
    MPI_Send(&r, sizeof r, MPI_BYTE, 0, kTagReport, MPI_COMM_WORLD);
    if (r.payloadBytes > 0)
        MPI_Send(payload.data(), int(r.payloadBytes), MPI_BYTE, 0, kTagPayload, MPI_COMM_WORLD);
    Grant g;
    if (r.status != kRankFailed)
        MPI_Recv(&g, sizeof g, MPI_BYTE, 0, kTagGrant, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    return g;
}

/// Every rank's text, on rank 0 (empty elsewhere).
std::vector<std::string> gatherText(const MpiRanks& ranks, const std::string& text)
{
    const int length = int(text.size());
    std::vector<int> lengths(size_t(ranks.size)), offsets(size_t(ranks.size));
    MPI_Gather(&length, 1, MPI_INT, lengths.data(), 1, MPI_INT, 0, MPI_COMM_WORLD);
    int total = 0;
    for (int i = 0; i < ranks.size; ++i) offsets[size_t(i)] = total, total += lengths[size_t(i)];
    std::vector<char> all(size_t(std::max(total, 1)));
    MPI_Gatherv(text.data(), length, MPI_CHAR, all.data(), lengths.data(), offsets.data(), MPI_CHAR,
                0, MPI_COMM_WORLD);
    std::vector<std::string> out;
    if (ranks.rank == 0)
        for (int i = 0; i < ranks.size; ++i)
            out.emplace_back(all.data() + offsets[size_t(i)], size_t(lengths[size_t(i)]));
    return out;
}

/// Whether every rank got through a step; `error` is this rank's failure (empty: none). Rank
/// 0 says the failures: once where every rank failed alike, else each naming its rank.
bool agree(const MpiRanks& ranks, const std::string& error)
{
    const std::vector<std::string> errors = gatherText(ranks, error);
    int failed = error.empty() ? 0 : 1, anyFailed = 0;
    MPI_Allreduce(&failed, &anyFailed, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
    if (!anyFailed) return true;
    if (ranks.rank == 0) {
        // Said once, without a rank, where every rank failed alike or rank 0 alone failed at
        // a step only it takes (the outputs).
        std::vector<int> failing;
        for (int i = 0; i < ranks.size; ++i)
            if (!errors[size_t(i)].empty()) failing.push_back(i);
        const std::string& first = errors[size_t(failing[0])];
        const bool alike =
            std::all_of(failing.begin(), failing.end(),
                        [&](int i) { return errors[size_t(i)] == first; }) &&
            (int(failing.size()) == ranks.size || (failing.size() == 1 && failing[0] == 0));
        if (alike) {
            std::fprintf(stderr, "vdbmarch: %s\n", first.c_str());
        } else {
            for (int i = 0; i < ranks.size; ++i)
                if (!errors[size_t(i)].empty())
                    std::fprintf(stderr, "vdbmarch: rank %d: %s\n", i, errors[size_t(i)].c_str());
        }
    }
    return false;
}

/// Runs `step`, returning its failure's message (empty where it succeeded).
std::string attempt(const std::function<void()>& step)
{
    try {
        step();
        return {};
    } catch (const std::exception& e) {
        return e.what();
    }
}

/// The backend and threads of this rank: `auto` takes the host's GPU of the rank's local
/// number where there is one, else the CPU; CPU ranks share the host's cores unless --threads
/// says otherwise.
void chooseBackend(const MpiRanks& ranks, RenderOptions& o)
{
    if (o.backend == "auto")
        o.backend = selectCudaDevice(ranks.localRank) == ranks.localRank ? "cuda" : "cpu";
    else if (o.backend == "cuda")
        selectCudaDevice(ranks.localRank);  // several ranks may share a device
    if (o.backend == "cpu" && o.threads == 0) {
        const int cores = int(std::max(1u, std::thread::hardware_concurrency()));
        o.threads = std::max(1, cores / ranks.localSize);
    }
}

/// What this rank renders on, for the stats: "cpu, 4 threads" or "cuda, NVIDIA H100 ...".
std::string rankDevice(const RenderOptions& o)
{
    if (o.backend == "cuda") return "cuda, " + probeCuda().name;
    return "cpu, " + std::to_string(o.threads) + " thread" + (o.threads == 1 ? "" : "s");
}

/// The bands a rank asks for at once: one on the CPU; on a GPU enough rows to fill it (four
/// times its resident threads), fewer as the frame's end nears (Dealer::take).
int64_t bandsWanted(const RenderOptions& o, int width)
{
    if (o.backend != "cuda") return 1;
    const int64_t threads = int64_t(4) * 2048 * std::max(1, probeCuda().multiprocessors);
    return std::max<int64_t>(1, threads / (int64_t(width) * kBandRows));
}

/// Passes (--progress, --time-limit) estimate their noise on one process; refused over ranks.
void refusePasses(const RenderOptions& o)
{
    if (o.passes || o.timeLimit > 0.0)
        throw std::invalid_argument(
            "--progress and --time-limit render in passes on one process, not over MPI ranks");
}

int renderFrameOverRanks(const MpiRanks& ranks, const RenderOptions& options)
{
    RenderOptions o = options;
    const bool speaks = ranks.rank == 0;
    if (!speaks) o.quiet = true;
    OutputFiles outputs;
    std::string error = attempt([&] {
        refusePasses(o);
        if (!o.aov.empty())
            throw std::invalid_argument(
                "--aov renders its layers on one process, not over MPI ranks (a sequence's "
                "frames take them, each on its rank)");
        if (speaks) addFrameOutputs(outputs, o);
    });
    if (!agree(ranks, error)) return 1;
    RunTimes times;
    Scene scene;
    error = attempt([&] {
        scene = loadFrame(o, -1, times);
        chooseBackend(ranks, o);
    });
    if (!agree(ranks, error)) return 1;

    const int width = scene.job.width, height = scene.job.height;
    const int64_t bands = (height + kBandRows - 1) / kBandRows;
    const int64_t wanted = bandsWanted(o, width);
    int64_t mine = 0;
    uint64_t primary = 0, shadow = 0;
    const auto begun = std::chrono::steady_clock::now();
    // One chunk of bands into `part`, its samples counted.
    const auto renderChunk = [&](const Grant& g, Image& part) {
        const int y0 = int(g.first) * kBandRows;
        scene.job.window =
            PixelWindow{0, y0, width, std::min(int(g.count) * kBandRows, height - y0)};
        const RenderStats s = renderScene(o, scene, part, {});
        mine += g.count;
        return s;
    };

    Image image;
    if (speaks) {
        image.width = width;
        image.height = height;
        image.rgba.assign(size_t(width) * size_t(height) * 4, 0.0f);
        std::mutex mutex;  // the image, the counts and the bar, for rank 0's two threads
        ProgressBar bar("rendering", !o.quiet);
        int64_t done = 0;
        const auto place = [&](const Grant& g, const float* rgba, uint64_t p, uint64_t sh) {
            std::lock_guard<std::mutex> lock(mutex);
            const size_t y0 = size_t(g.first) * kBandRows;
            const size_t rows = std::min(size_t(g.count) * kBandRows, size_t(height) - y0);
            std::memcpy(&image.rgba[y0 * size_t(width) * 4], rgba,
                        rows * size_t(width) * 4 * sizeof(float));
            primary += p, shadow += sh;
            done += g.count;
            bar.update(double(done) / double(bands));
        };
        Dealer dealer(bands, ranks.size);
        std::thread server([&] {
            dealer.serve([&](int, const Report& r, std::vector<char>& payload) {
                if (r.status == kDone && r.count > 0)
                    place(Grant{r.first, r.count}, reinterpret_cast<const float*>(payload.data()),
                          uint64_t(r.primary), uint64_t(r.shadow));
            });
        });
        error = attempt([&] {
            for (Grant g = dealer.take(wanted); g.count > 0; g = dealer.take(wanted)) {
                Image part;
                const RenderStats s = renderChunk(g, part);
                place(g, part.rgba.data(), s.densitySamples - s.shadowSamples, s.shadowSamples);
            }
        });
        if (!error.empty()) dealer.stop();
        server.join();
        bar.finish();
    } else {
        Report r;
        r.wanted = wanted;
        std::vector<char> payload;
        Grant g = ask(r, payload);
        while (g.count > 0) {
            Image part;
            RenderStats s;
            error = attempt([&] { s = renderChunk(g, part); });
            r = Report{};
            r.wanted = wanted;
            if (!error.empty()) {
                r.status = kRankFailed;
                payload.assign(error.begin(), error.end());
            } else {
                r.first = g.first, r.count = g.count;
                r.primary = int64_t(s.densitySamples - s.shadowSamples);
                r.shadow = int64_t(s.shadowSamples);
                const char* bytes = reinterpret_cast<const char*>(part.rgba.data());
                payload.assign(bytes, bytes + part.rgba.size() * sizeof(float));
            }
            r.payloadBytes = int64_t(payload.size());
            g = ask(r, payload);
        }
    }
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - begun).count();
    // Every rank's part, for the stats; then whether all got through.
    char part[256];
    std::snprintf(part, sizeof part,
                  "{\"rank\": %d, \"device\": \"%s\", \"bands\": %lld, \"seconds\": %.6f}",
                  ranks.rank, rankDevice(o).c_str(), (long long)mine, seconds);
    const std::vector<std::string> parts = gatherText(ranks, part);
    if (!agree(ranks, error) || !speaks) return error.empty() ? 0 : 1;

    RenderStats stats;
    stats.backend = "mpi";
    stats.device = std::to_string(ranks.size) + " ranks";
    stats.densitySamples = primary + shadow;
    stats.shadowSamples = shadow;
    stats.seconds = seconds;
    nlohmann::json extra;
    extra["band_rows"] = kBandRows;
    extra["ranks"] = nlohmann::json::array();
    for (const std::string& p : parts) extra["ranks"].push_back(nlohmann::json::parse(p));
    publishFrame(outputs, o, scene, image, stats, times, extra.dump());
    return 0;
}

int renderSequenceOverRanks(const MpiRanks& ranks, const RenderOptions& options)
{
    RenderOptions o = options;
    const bool speaks = ranks.rank == 0;
    FrameRange range;
    std::string error = attempt([&] {
        refusePasses(o);
        range = sequenceFrames(o);
        chooseBackend(ranks, o);
    });
    if (!agree(ranks, error)) return 1;

    // One frame: kFrameKept, kDone or kFrameFailed with its message.
    const auto renderOne = [&](int frame, std::string& message) {
        const RenderOptions f = frameOptions(o, frame);
        if (o.resume && frameComplete(f)) return kFrameKept;
        message = attempt([&] { renderFrame(f, frame, [](double) {}); });
        return message.empty() ? kDone : kFrameFailed;
    };
    if (!speaks) {
        Report r;
        std::vector<char> payload;
        for (Grant g = ask(r, payload); g.count > 0; g = ask(r, payload)) {
            std::string message;
            r = Report{};
            r.first = g.first, r.count = 1;
            r.status = renderOne(range.frame(int(g.first)), message);
            payload.assign(message.begin(), message.end());
            r.payloadBytes = int64_t(payload.size());
        }
        return 0;
    }
    std::mutex mutex;
    ProgressBar bar("frames", !o.quiet);
    int rendered = 0, kept = 0, done = 0;
    std::vector<int> failed;
    const auto tally = [&](int rank, int64_t index, int64_t status, const std::string& message) {
        std::lock_guard<std::mutex> lock(mutex);
        const int frame = range.frame(int(index));
        if (status == kDone) ++rendered;
        if (status == kFrameKept) ++kept;
        if (status == kFrameFailed) {
            bar.finish();
            std::fprintf(stderr, "vdbmarch: frame %d (rank %d): %s\n", frame, rank,
                         message.c_str());
            failed.push_back(frame);
        }
        bar.update(double(++done) / range.count());
    };
    Dealer dealer(range.count(), ranks.size);
    std::thread server([&] {
        dealer.serve([&](int rank, const Report& r, std::vector<char>& payload) {
            if (r.count > 0)
                tally(rank, r.first, r.status, std::string(payload.begin(), payload.end()));
        });
    });
    for (Grant g = dealer.take(1); g.count > 0; g = dealer.take(1)) {
        std::string message;
        const Status s = renderOne(range.frame(int(g.first)), message);
        tally(0, g.first, s, message);
    }
    server.join();
    bar.finish();
    std::sort(failed.begin(), failed.end());
    std::string list;
    for (size_t i = 0; i < failed.size(); ++i) list += (i ? ", " : "") + std::to_string(failed[i]);
    if (!o.quiet || !failed.empty())
        std::fprintf(stderr,
                     "vdbmarch: %d frames over %d ranks: %d rendered, %d kept (complete), %zu "
                     "failed%s\n",
                     range.count(), ranks.size, rendered, kept, failed.size(),
                     failed.empty() ? "" : (" (" + list + ")").c_str());
    return failed.empty() ? 0 : 1;
}

/// Whether an MPI launcher (mpirun, srun) started this process.
bool launchedByMpi()
{
    for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_SIZE"})
        if (std::getenv(v)) return true;
    return false;
}

}  // namespace

MpiSession::MpiSession(int& argc, char**& argv)
{
    if (!launchedByMpi()) return;
    // Rank 0 calls MPI from its dealing thread while its main thread renders, never both.
    int provided = 0;
    MPI_Init_thread(&argc, &argv, MPI_THREAD_SERIALIZED, &provided);
    mStarted = true;
    MPI_Comm_rank(MPI_COMM_WORLD, &mRanks.rank);
    MPI_Comm_size(MPI_COMM_WORLD, &mRanks.size);
    MPI_Comm host;
    MPI_Comm_split_type(MPI_COMM_WORLD, MPI_COMM_TYPE_SHARED, mRanks.rank, MPI_INFO_NULL, &host);
    MPI_Comm_rank(host, &mRanks.localRank);
    MPI_Comm_size(host, &mRanks.localSize);
    MPI_Comm_free(&host);
    if (provided < MPI_THREAD_SERIALIZED && mRanks.size > 1) {
        if (mRanks.rank == 0)
            std::fprintf(stderr, "vdbmarch: this MPI does not allow calls from a second thread\n");
        MPI_Abort(MPI_COMM_WORLD, 1);
    }
}

MpiSession::~MpiSession()
{
    if (mStarted) MPI_Finalize();
}

int renderOverRanks(const MpiRanks& ranks, const RenderOptions& o)
{
    return o.frames.empty() ? renderFrameOverRanks(ranks, o) : renderSequenceOverRanks(ranks, o);
}

}  // namespace vdbm
