// A test fixture that runs the vdbmarch executable in a folder of the test's own.
#pragma once

#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

namespace vdbm {

namespace fs = std::filesystem;

class Cli : public ::testing::Test {
protected:
    void SetUp() override
    {
        dir = fs::temp_directory_path() /
              ("vdbmarch-cli-" + std::to_string(::getpid()) + "-" +
               ::testing::UnitTest::GetInstance()->current_test_info()->name());
        fs::remove_all(dir);
        fs::create_directories(dir);
    }
    void TearDown() override { fs::remove_all(dir); }

    /// Runs vdbmarch with `args`; returns its exit status, with stderr in `err`. `shell` goes
    /// before the command in the same shell (a limit on the process, say).
    int run(const std::string& args, const std::string& shell = "")
    {
        const fs::path errFile = dir / "stderr.txt";
        const std::string cmd = shell + std::string(VDBMARCH_EXE) + " " + args + " 2>" +
                                errFile.string() + " >/dev/null";
        const int status = std::system(cmd.c_str());
        std::ifstream in(errFile);
        err.assign(std::istreambuf_iterator<char>(in), {});
        return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    }
    std::string data(const char* rel) const { return std::string(VDBMARCH_DATA) + "/" + rel; }
    /// The files left in the test's folder (but stderr.txt and scenes), sorted.
    std::string leftovers() const
    {
        std::vector<std::string> found;
        for (const auto& e : fs::directory_iterator(dir))
            if (e.path().filename() != "stderr.txt" && e.path().extension() != ".json")
                found.push_back(e.path().filename().string());
        std::sort(found.begin(), found.end());
        std::string names;
        for (const std::string& n : found) names += n + " ";
        return names;
    }

    fs::path dir;
    std::string err;
};

}  // namespace vdbm
