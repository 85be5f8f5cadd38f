// Google Benchmark cases: one march of N steps per variant, T read once or after every step.
#include "march/attenuation_bench.h"

#include <benchmark/benchmark.h>

using namespace vdbm;

template <Attenuation A>
static void BM_March(benchmark::State& state)
{
    const int n = int(state.range(0));
    const bool every = state.range(1) != 0;
    const float sdt = sigmaDtFor(n, 10.0);
    float check = 0.0f;
    for (auto _ : state) benchmark::DoNotOptimize(benchMarch<A>(n, sdt, every, check));
    state.SetItemsProcessed(state.iterations() * n);
    const double exact = exactTransmittance(n, sdt);
    state.counters["rel_error"] = attenuationRelError(benchMarch<A>(n, sdt, false, check), exact);
}

#define VDBM_ATTENUATION_CASE(A) \
    BENCHMARK_TEMPLATE(BM_March, A)->ArgsProduct({{10, 1000, 100000}, {0, 1}})
VDBM_ATTENUATION_CASE(Attenuation::Incremental);
VDBM_ATTENUATION_CASE(Attenuation::Powf);
VDBM_ATTENUATION_CASE(Attenuation::Pow);
VDBM_ATTENUATION_CASE(Attenuation::OpticalDepth);
