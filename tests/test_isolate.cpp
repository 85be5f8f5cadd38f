// The isolated reader: answers, errors and deaths come back as they happened, and a child
// never inherits another thread's locks.
#include "core/isolate.h"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <csignal>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

using namespace vdbm;

namespace {

std::string echo(const std::string& argument) { return "read " + argument; }
std::string throwing(const std::string& argument) { throw std::runtime_error("bad " + argument); }
std::string looping(const std::string&)
{
    for (;;) ::pause();
}
std::string crashing(const std::string&)
{
    std::raise(SIGSEGV);
    return {};
}
std::string allocating(const std::string&)
{
    std::vector<std::string> v;
    for (int i = 0; i < 2000; ++i) v.emplace_back(64 + i % 200, 'y');
    return std::to_string(v.size());
}
std::string parentPid(const std::string&) { return std::to_string(::getppid()); }

[[maybe_unused]] const bool kKnown = registerIsolatedReader("test.echo", echo) &&
                                     registerIsolatedReader("test.throwing", throwing) &&
                                     registerIsolatedReader("test.looping", looping) &&
                                     registerIsolatedReader("test.crashing", crashing) &&
                                     registerIsolatedReader("test.allocating", allocating) &&
                                     registerIsolatedReader("test.parent", parentPid);

constexpr uint64_t kGiB = 1ull << 30;

}  // namespace

TEST(Isolate, AnswersErrorsAndDeathsComeBackAsTheyHappened)
{
    IsolatedResult r = runIsolated("test.echo", "a/b.vdb", kGiB, 5);
    EXPECT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.data, "read a/b.vdb");

    r = runIsolated("test.throwing", "x", kGiB, 5);
    EXPECT_FALSE(r.ok);
    EXPECT_EQ(r.error, "bad x");
    EXPECT_EQ(r.death, IsolatedResult::Death::None);

    r = runIsolated("test.looping", "", kGiB, 1);
    EXPECT_FALSE(r.ok);
    EXPECT_EQ(r.error, "the reader did not finish in 1 s");
    EXPECT_EQ(r.reason("VDB"), "corrupt VDB file (the reader did not finish in 1 s)");

    r = runIsolated("test.crashing", "", kGiB, 5);
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.error.find("the reader crashed (signal 11"), std::string::npos) << r.error;
    EXPECT_EQ(r.death, IsolatedResult::Death::OfTheFile);

    r = runIsolated("test.nobody", "", kGiB, 5);
    EXPECT_FALSE(r.ok);
    EXPECT_EQ(r.error, "no reader named 'test.nobody' in this program");
}

/// Children come from the service, not from this (threaded) process; a child forked from a
/// threaded process under AddressSanitizer waited for good on an allocator lock that another
/// thread held when it forked (1 child in 100 with 4 threads allocating).
TEST(Isolate, ChildrenFinishWhileOtherThreadsAllocate)
{
    const IsolatedResult parent = runIsolated("test.parent", "", kGiB, 5);
    ASSERT_TRUE(parent.ok) << parent.error;
    EXPECT_NE(parent.data, std::to_string(::getpid())) << "the child was forked from the tests";

    std::atomic<bool> stop{false};
    std::vector<std::thread> churn;
    for (int t = 0; t < 4; ++t)
        churn.emplace_back([&] {
            while (!stop) {
                std::vector<std::string> v;
                for (int i = 0; i < 64; ++i) v.emplace_back(1000 + i * 37, 'x');
            }
        });
    int failed = 0;
    std::string why;
    for (int i = 0; i < 100; ++i) {
        const IsolatedResult r = runIsolated("test.allocating", "", kGiB, 5);
        if (!r.ok || r.data != "2000") ++failed, why = r.error;
    }
    stop = true;
    for (auto& t : churn) t.join();
    EXPECT_EQ(failed, 0) << why;
}

/// A service killed from outside is started again for the next file.
TEST(Isolate, AServiceKilledFromOutsideIsStartedAgain)
{
    const IsolatedResult first = runIsolated("test.parent", "", kGiB, 5);
    ASSERT_TRUE(first.ok) << first.error;
    const pid_t service = pid_t(std::stol(first.data));
    ASSERT_NE(service, ::getpid());
    ASSERT_EQ(::kill(service, SIGKILL), 0);
    ASSERT_EQ(::waitpid(service, nullptr, 0), service);  // dead, its end of the socket closed
    const IsolatedResult again = runIsolated("test.echo", "f", kGiB, 5);
    EXPECT_TRUE(again.ok) << again.error;
    EXPECT_EQ(again.data, "read f");
}
