#include "march/attenuation_bench.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>

namespace vdbm {

double exactTransmittance(int steps, float sigmaDt)
{
    long double tau = 0.0L;
    for (int i = 0; i < steps; ++i) tau += (long double)sigmaDt * (long double)benchDensity(i);
    return double(expl(-tau));
}

float sigmaDtFor(int steps, double tau)
{
    long double sum = 0.0L;
    for (int i = 0; i < steps; ++i) sum += (long double)benchDensity(i);
    return float((long double)tau / sum);
}

namespace {

/// Seconds per call of f, repeated until at least 20 ms have passed (best of 3 such rounds).
template <class F>
double timePerCall(F&& f)
{
    double best = 1e30;
    for (int round = 0; round < 3; ++round) {
        long reps = 0;
        const auto start = std::chrono::steady_clock::now();
        double elapsed = 0.0;
        do {
            f();
            ++reps;
            elapsed =
                std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        } while (elapsed < 0.02);
        best = std::min(best, elapsed / double(reps));
    }
    return best;
}

}  // namespace

double attenuationRelError(double t, double exact)
{
    return exact < 1.17549435e-38 ? std::fabs(t - exact) : std::fabs(t - exact) / exact;
}

std::vector<AttenuationResult> benchAttenuationCpu(const std::vector<int>& steps,
                                                   const std::vector<double>& taus)
{
    std::vector<AttenuationResult> out;
    volatile float sink = 0.0f;
    for (int n : steps)
        for (double tau : taus) {
            const float sdt = sigmaDtFor(n, tau);
            const double exact = exactTransmittance(n, sdt);
            for (const auto& variant : kAttenuationNames) {
                dispatchAttenuation(variant.value, [&](auto v) {
                    constexpr Attenuation A = decltype(v)::value;
                    AttenuationResult r = attenuationCase(A, "cpu", n, tau, exact);
                    float check = 0.0f;
                    r.t = benchMarch<A>(n, sdt, false, check);
                    r.relError = attenuationRelError(r.t, exact);
                    r.nsAccumulate =
                        timePerCall([&] { sink = sink + benchMarch<A>(n, sdt, false, check); }) *
                        1e9 / n;
                    r.nsReadEveryStep =
                        timePerCall([&] { sink = sink + benchMarch<A>(n, sdt, true, check); }) *
                        1e9 / n;
                    sink = sink + check;
                    out.push_back(r);
                    return 0;
                });
            }
        }
    return out;
}

std::string attenuationCsv(const std::vector<AttenuationResult>& rs)
{
    std::ostringstream os;
    os.precision(9);
    os << "backend,variant,steps,tau,ns_per_step_accumulate,ns_per_step_read_every_step,t,exact,"
          "rel_error\n";
    for (const AttenuationResult& r : rs)
        os << r.backend << ',' << attenuationName(r.variant) << ',' << r.steps << ',' << r.tau
           << ',' << r.nsAccumulate << ',' << r.nsReadEveryStep << ',' << r.t << ',' << r.exact
           << ',' << r.relError << '\n';
    return os.str();
}

std::string attenuationMarkdown(const std::vector<AttenuationResult>& rs)
{
    std::ostringstream os;
    os << "| backend | variant | steps | tau | ns/step (T at end) | ns/step (T every step) | "
          "rel. error |\n| --- | --- | --- | --- | --- | --- | --- |\n";
    char buf[256];
    for (const AttenuationResult& r : rs) {
        std::snprintf(buf, sizeof buf, "| %s | %s | %d | %g | %.3g | %.3g | %.2e |\n",
                      r.backend.c_str(), attenuationName(r.variant), r.steps, r.tau, r.nsAccumulate,
                      r.nsReadEveryStep, r.relError);
        os << buf;
    }
    return os.str();
}

}  // namespace vdbm
