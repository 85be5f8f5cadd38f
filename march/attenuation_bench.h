// The attenuation microbenchmark: what each variant costs per step and how far its final
// transmittance is from the closed form, over step counts and optical depths, on the CPU and
// (when a device exists) the GPU. Used by `vdbmarch bench attenuation` and bench/.
#pragma once

#include "march/attenuation.h"

#include <string>
#include <vector>

namespace vdbm {

struct AttenuationResult {
    Attenuation variant = Attenuation::Incremental;
    std::string backend;       ///< "cpu" or "cuda"
    int steps = 0;
    double tau = 0.0;          ///< optical depth of the whole march
    double nsAccumulate = 0;   ///< ns per step, T read once at the end
    double nsReadEveryStep = 0;///< ns per step, T read after every step (as lit samples do)
    double t = 0.0, exact = 0.0;
    double relError = 0.0;     ///< |T - exact| / exact (absolute where exact < FLT_MIN)
};

/// A result row before its timings: the case, and the closed form it is measured against.
inline AttenuationResult attenuationCase(Attenuation a, const char* backend, int steps, double tau,
                                         double exact)
{
    AttenuationResult r;
    r.variant = a;
    r.backend = backend;
    r.steps = steps;
    r.tau = tau;
    r.exact = exact;
    return r;
}

/// The density of step i of the benchmark's march: 0.5 .. 1.5, varied so no step repeats the
/// same rounding; identical on both sides.
VDBM_HOSTDEV inline float benchDensity(int i)
{
    const float f = float(i) * 0.61803398875f;
    return 0.5f + (f - floorf(f));
}

/// The benchmark's march: `steps` steps of variant A with sigma_t dt = sigmaDt, reading T after
/// every step (summed into `checksum`) or only at the end. The same code on both sides.
template <Attenuation A>
VDBM_HOSTDEV inline float benchMarch(int steps, float sigmaDt, bool readEveryStep, float& checksum)
{
    Transmittance<A> tr;
    tr.begin(Vec3(sigmaDt), 1.0f);
    float sum = 0.0f;
    for (int i = 0; i < steps; ++i) {
        tr.add(benchDensity(i));
        if (readEveryStep) sum += tr.value().x;
    }
    checksum += sum;
    return tr.value().x;
}

/// The exact transmittance of the march, from the same float inputs, in long double.
double exactTransmittance(int steps, float sigmaDt);

/// sigma_t * dt (float) for which `steps` steps of benchDensity reach optical depth `tau`.
float sigmaDtFor(int steps, double tau);

std::vector<AttenuationResult> benchAttenuationCpu(const std::vector<int>& steps,
                                                   const std::vector<double>& taus);
/// Empty (with `why` set) where no CUDA device is available.
std::vector<AttenuationResult> benchAttenuationCuda(const std::vector<int>& steps,
                                                    const std::vector<double>& taus,
                                                    std::string& why);

double attenuationRelError(double t, double exact);

/// CSV (header + rows) and a Markdown table of results.
std::string attenuationCsv(const std::vector<AttenuationResult>& r);
std::string attenuationMarkdown(const std::vector<AttenuationResult>& r);

}  // namespace vdbm
