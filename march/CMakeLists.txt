if(VDBMARCH_CUDA)
  add_library(vdbmarch_march STATIC render_cpu.cpp isolate.cpp attenuation_bench.cpp render_cuda.cu
    frame_stage.cu attenuation_cuda.cu)
  target_link_libraries(vdbmarch_march PUBLIC CUDA::cudart_static)
  set_target_properties(vdbmarch_march PROPERTIES CUDA_SEPARABLE_COMPILATION OFF)
  # --expt-relaxed-constexpr: std::numeric_limits and friends in NanoVDB's headers;
  # --fmad=false: no fused multiply-adds, as the host build (-ffp-contract=off), so CPU and GPU
  # round alike; fused noise arithmetic moved threshold-edge pixels by 2.6e-4 (measured on H100).
  target_compile_options(vdbmarch_march PRIVATE
    $<$<COMPILE_LANGUAGE:CUDA>:--expt-relaxed-constexpr --extended-lambda -lineinfo --fmad=false>)
  target_compile_definitions(vdbmarch_march PUBLIC VDBMARCH_HAVE_CUDA)
  # Blocks per SM the compiler must leave registers for (caps registers; 0: its own choice).
  set(VDBMARCH_CUDA_MIN_BLOCKS 0 CACHE STRING "__launch_bounds__ min blocks per SM of the render kernel")
  target_compile_definitions(vdbmarch_march PRIVATE VDBM_CUDA_MIN_BLOCKS=${VDBMARCH_CUDA_MIN_BLOCKS})
  # Grid samples the one-lane render kernels read at once (render_cuda.cu, kernelReadAhead).
  set(VDBMARCH_CUDA_READ_AHEAD 1 CACHE STRING "grid samples a one-lane CUDA kernel's march reads at once (1, 2, 4)")
  set_property(CACHE VDBMARCH_CUDA_READ_AHEAD PROPERTY STRINGS 1 2 4)
  if(NOT VDBMARCH_CUDA_READ_AHEAD MATCHES "^(1|2|4)$")
    message(FATAL_ERROR "VDBMARCH_CUDA_READ_AHEAD is '${VDBMARCH_CUDA_READ_AHEAD}': it must be 1, 2 or 4")
  endif()
  target_compile_definitions(vdbmarch_march PRIVATE VDBM_CUDA_READ_AHEAD=${VDBMARCH_CUDA_READ_AHEAD})
else()
  add_library(vdbmarch_march STATIC render_cpu.cpp isolate.cpp attenuation_bench.cpp
    render_cuda_stub.cpp)
endif()
target_include_directories(vdbmarch_march PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(vdbmarch_march PUBLIC vdbmarch_density TBB::tbb)
