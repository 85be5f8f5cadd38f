// A run's outputs are published together or not at all, and leave no temporaries behind.
#include "cli/outputs.h"

#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <string>

namespace vdbm {
namespace {

namespace fs = std::filesystem;

class Outputs : public ::testing::Test {
protected:
    void SetUp() override
    {
        dir = fs::temp_directory_path() /
              ("vdbmarch-outputs-" + std::to_string(::getpid()) + "-" +
               ::testing::UnitTest::GetInstance()->current_test_info()->name());
        fs::remove_all(dir);
        fs::create_directories(dir);
    }
    void TearDown() override { fs::remove_all(dir); }

    std::string path(const char* name) const { return (dir / name).string(); }
    std::set<std::string> names() const
    {
        std::set<std::string> out;
        for (const auto& e : fs::directory_iterator(dir)) out.insert(e.path().filename().string());
        return out;
    }
    static void writeText(const std::string& file, const std::string& text)
    {
        std::ofstream out(file);
        out << text;
        if (!out) throw std::runtime_error(file + ": cannot write");
    }
    static std::string readText(const std::string& file)
    {
        std::ifstream in(file);
        return std::string(std::istreambuf_iterator<char>(in), {});
    }

    fs::path dir;
};

TEST_F(Outputs, AllArePublishedTogetherAfterTheLastIsWritten)
{
    OutputFiles out;
    out.add(path("a.txt"));
    out.add(path("b.txt"));
    out.write(path("a.txt"), [](const std::string& f) { writeText(f, "A"); });
    out.write(path("b.txt"), [](const std::string& f) { writeText(f, "B"); });
    EXPECT_FALSE(fs::exists(path("a.txt")));  // still a temporary
    EXPECT_FALSE(fs::exists(path("b.txt")));
    out.publish();
    EXPECT_EQ(readText(path("a.txt")), "A");
    EXPECT_EQ(readText(path("b.txt")), "B");
    EXPECT_EQ(names(), (std::set<std::string>{"a.txt", "b.txt"}));
}

TEST_F(Outputs, AFailedWriteLeavesEveryEarlierFileAsItWas)
{
    writeText(path("a.txt"), "old");
    {
        OutputFiles out;
        out.add(path("a.txt"));
        out.add(path("b.txt"));
        out.write(path("a.txt"), [](const std::string& f) { writeText(f, "new"); });
        try {
            out.write(path("b.txt"),
                      [](const std::string& f) { throw std::runtime_error(f + ": disk full"); });
            FAIL() << "the failed write did not throw";
        } catch (const OutputError& e) {
            // Named by its target, not by the temporary it was written to.
            EXPECT_EQ(std::string(e.what()), path("b.txt") + ": disk full");
        }
    }
    EXPECT_EQ(readText(path("a.txt")), "old");
    EXPECT_EQ(names(), std::set<std::string>{"a.txt"});  // no temporaries, no b.txt
}

TEST_F(Outputs, PathsThatCannotBeWrittenAreRefusedWhenAdded)
{
    fs::create_directories(dir / "sub");
    const auto refused = [](const std::string& p, const std::string& what) {
        OutputFiles out;
        try {
            out.add(p, "--png");
        } catch (const OutputError& e) {
            return std::string(e.what()).find(what) != std::string::npos;
        }
        return false;
    };
    EXPECT_TRUE(refused("", "--png: the file name is empty"));
    EXPECT_TRUE(refused(path("sub"), "is a folder"));
    EXPECT_TRUE(refused(path("sub/"), "folder"));
    EXPECT_TRUE(refused(path("no/such/x.png"), "does not exist"));
    OutputFiles out;
    out.add(path("x.exr"));
    EXPECT_THROW(out.add((dir / "sub/../x.exr").string()), OutputError);
    EXPECT_EQ(names(), std::set<std::string>{"sub"});
}

TEST_F(Outputs, ASignalDuringAWriteRemovesTheTemporaries)
{
    for (int sig : {SIGINT, SIGTERM}) {
        const pid_t child = ::fork();
        ASSERT_GE(child, 0);
        if (child == 0) {
            OutputFiles out;
            out.add(path("a.txt"));
            out.add(path("b.txt"));
            out.write(path("a.txt"), [](const std::string& f) { writeText(f, "A"); });
            out.write(path("b.txt"), [sig](const std::string& f) {
                writeText(f, "half");
                ::raise(sig);
            });
            ::_exit(3);  // not reached: the signal ends the process
        }
        int status = 0;
        ASSERT_EQ(::waitpid(child, &status, 0), child);
        ASSERT_TRUE(WIFSIGNALED(status)) << "the child exited with " << WEXITSTATUS(status);
        EXPECT_EQ(WTERMSIG(status), sig);
        EXPECT_TRUE(names().empty()) << "left: " << *names().begin();
    }
}

TEST_F(Outputs, TemporariesOfRunsThatAreGoneAreRemoved)
{
    // 999999999 is above any pid_max Linux allows; pid 1 always runs.
    writeText(path(".x.tmp999999999.exr"), "stale");
    writeText(path(".x.tmp1.exr"), "a live process's");
    writeText(path(".y.tmp999999999.exr"), "another file's");
    OutputFiles out;
    out.add(path("x.exr"));
    EXPECT_EQ(names(), (std::set<std::string>{".x.tmp1.exr", ".y.tmp999999999.exr"}));
}

}  // namespace
}  // namespace vdbm
