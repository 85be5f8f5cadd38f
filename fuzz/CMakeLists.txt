# libFuzzer harnesses (clang only: -fsanitize=fuzzer), built where VDBMARCH_FUZZ is on, with the
# libraries they call instrumented for coverage and AddressSanitizer (scripts/test).
foreach(target scene nanovdb vdb mesh)
  set(_source fuzz_${target}.cpp)
  if(target STREQUAL "nanovdb" OR target STREQUAL "vdb")
    set(_source fuzz_grid.cpp)
  endif()
  add_executable(vdbmarch_fuzz_${target} ${_source})
  target_include_directories(vdbmarch_fuzz_${target} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(vdbmarch_fuzz_${target} PRIVATE vdbmarch_cli vdbmarch_volume vdbmarch_mesh)
  target_link_options(vdbmarch_fuzz_${target} PRIVATE -fsanitize=fuzzer)
endforeach()
target_compile_definitions(vdbmarch_fuzz_nanovdb PRIVATE VDBM_FUZZ_EXTENSION="nvdb")
target_compile_definitions(vdbmarch_fuzz_vdb PRIVATE VDBM_FUZZ_EXTENSION="vdb")
