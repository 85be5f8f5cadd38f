# The integrator and its two backends. Each backend's specializations are spread over one
# translation unit per field type, so that they compile in parallel.
set(_cpu_sources render.cpp transport_plan.cpp passes.cpp depth.cpp render_cpu.cpp render_cpu_grid.cpp
  render_cpu_procedural.cpp attenuation_bench.cpp)
if(VDBMARCH_CUDA)
  add_library(vdbmarch_march STATIC ${_cpu_sources}
    render_cuda.cu device_scene.cu frame_stage.cu attenuation_cuda.cu
    render_cuda_grid.cu render_cuda_bounded_grid.cu render_cuda_noise.cu render_cuda_leaf.cu
    render_cuda_sum.cu render_cuda_bounded_sum.cu)
  target_link_libraries(vdbmarch_march PUBLIC CUDA::cudart_static)
  set_target_properties(vdbmarch_march PROPERTIES CUDA_SEPARABLE_COMPILATION OFF)
  # --expt-relaxed-constexpr: std::numeric_limits and friends in NanoVDB's headers;
  # --fmad=false: no fused multiply-adds, as the host build (-ffp-contract=off), so CPU and GPU
  # round alike (fused noise arithmetic moved threshold-edge pixels by 2.6e-4 on an H100).
  target_compile_options(vdbmarch_march PRIVATE
    $<$<COMPILE_LANGUAGE:CUDA>:--expt-relaxed-constexpr --extended-lambda -lineinfo --fmad=false>)
  target_compile_definitions(vdbmarch_march PUBLIC VDBMARCH_HAVE_CUDA)
else()
  add_library(vdbmarch_march STATIC ${_cpu_sources} render_cuda_stub.cpp)
endif()
target_link_libraries(vdbmarch_march PUBLIC vdbmarch_density vdbmarch_core TBB::tbb)
