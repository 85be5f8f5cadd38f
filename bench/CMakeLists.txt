# Benchmark drivers. vdbmarch_bench takes its charts from the command line's library.
add_executable(vdbmarch_bench render_bench.cpp)
target_link_libraries(vdbmarch_bench PRIVATE vdbmarch_cli vdbmarch_march vdbmarch_volume)

if(VDBMARCH_CUDA)
  add_executable(vdbmarch_bvh_bench bvh_bench.cpp bvh_gpu.cu)
  target_compile_options(vdbmarch_bvh_bench PRIVATE $<$<COMPILE_LANGUAGE:CUDA>:--expt-relaxed-constexpr --fmad=false>)
else()
  add_executable(vdbmarch_bvh_bench bvh_bench.cpp bvh_gpu_stub.cpp)
endif()
target_link_libraries(vdbmarch_bvh_bench PRIVATE vdbmarch_mesh)

add_executable(vdbmarch_attenuation_bench attenuation_bench.cpp)
target_link_libraries(vdbmarch_attenuation_bench PRIVATE vdbmarch_march)

# Google Benchmark cases of the attenuation variants (CPU).
find_package(benchmark QUIET)
if(benchmark_FOUND)
  add_executable(vdbmarch_gbench attenuation_gbench.cpp)
  target_link_libraries(vdbmarch_gbench PRIVATE vdbmarch_march benchmark::benchmark_main)
endif()
