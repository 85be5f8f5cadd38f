// Attenuation microbenchmark driver: every variant on the CPU and (where a device exists) the
// GPU, for step counts 10 .. 1e6 and optical depths 1e-6 .. 1e3; ns per step and the relative
// error of the final transmittance against the closed form (long double). Writes
// attenuation.csv and attenuation.md into OUTDIR. No OpenImageIO: it runs on the GPU machine.
// `vdbmarch bench attenuation` runs the same measurement and also draws the chart.
//
//   vdbmarch_attenuation_bench OUTDIR [--quick] [--no-cpu]
#include "march/attenuation_bench.h"

#include <cstdio>
#include <cstring>
#include <fstream>

using namespace vdbm;

int main(int argc, char** argv)
{
    if (argc < 2) {
        std::fprintf(stderr, "usage: vdbmarch_attenuation_bench OUTDIR [--quick] [--no-cpu]\n");
        return 2;
    }
    bool quick = false, cpu = true;
    for (int i = 2; i < argc; ++i) {
        if (!std::strcmp(argv[i], "--quick"))
            quick = true;
        else if (!std::strcmp(argv[i], "--no-cpu"))
            cpu = false;
        else {
            std::fprintf(stderr, "vdbmarch_attenuation_bench: unknown argument '%s'\n", argv[i]);
            return 2;
        }
    }
    const std::vector<int> steps =
        quick ? std::vector<int>{10, 1000} : std::vector<int>{10, 100, 1000, 10000, 100000, 1000000};
    const std::vector<double> taus =
        quick ? std::vector<double>{1e-3, 10} : std::vector<double>{1e-6, 1e-3, 1, 10, 80, 1e3};
    std::vector<AttenuationResult> all;
    if (cpu) all = benchAttenuationCpu(steps, taus);
    std::string why;
    const std::vector<AttenuationResult> gpu = benchAttenuationCuda(steps, taus, why);
    if (gpu.empty()) std::fprintf(stderr, "vdbmarch_attenuation_bench: GPU: %s\n", why.c_str());
    all.insert(all.end(), gpu.begin(), gpu.end());
    const std::string dir = argv[1];
    std::ofstream(dir + "/attenuation.csv") << attenuationCsv(all);
    std::ofstream(dir + "/attenuation.md") << attenuationMarkdown(all);
    std::printf("%s", attenuationMarkdown(all).c_str());
    return 0;
}
