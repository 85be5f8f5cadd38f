# libFuzzer harnesses (clang only: -fsanitize=fuzzer), built where VDBMARCH_FUZZ is on, with the
# libraries they call instrumented for coverage and AddressSanitizer (scripts/test --sanitize).
foreach(target scene nanovdb vdb mesh)
  add_executable(vdbmarch_fuzz_${target} fuzz_${target}.cpp)
  target_include_directories(vdbmarch_fuzz_${target} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(vdbmarch_fuzz_${target} PRIVATE vdbmarch_cli vdbmarch_volume vdbmarch_mesh)
  target_link_options(vdbmarch_fuzz_${target} PRIVATE -fsanitize=fuzzer)
endforeach()
