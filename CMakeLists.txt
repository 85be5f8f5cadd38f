cmake_minimum_required(VERSION 3.22)
project(vdbmarch VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB)

option(VDBMARCH_TESTS "Build the tests" ON)
option(VDBMARCH_BENCH "Build the benchmarks" ON)
option(VDBMARCH_FUZZ "Build the libFuzzer harnesses (clang, with -fsanitize=fuzzer-no-link)" OFF)

find_package(TBB REQUIRED)
find_package(OpenEXR CONFIG REQUIRED)
find_package(PNG REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)

add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-Wall> $<$<COMPILE_LANGUAGE:CXX>:-Wextra>
                    # Compensated sums and products must round as written (march/attenuation.h).
                    $<$<COMPILE_LANGUAGE:CXX>:-ffp-contract=off>)

# CUDA is optional: on when nvcc is found. The GPU build is compiled (and linked) in CI, which
# has no GPU; its tests skip there with a visible reason.
include(CheckLanguage)
check_language(CUDA)
if(NOT DEFINED CMAKE_CUDA_COMPILER AND EXISTS /usr/local/cuda/bin/nvcc)
  set(CMAKE_CUDA_COMPILER /usr/local/cuda/bin/nvcc)
endif()
set(_cuda_default OFF)
if(CMAKE_CUDA_COMPILER)
  set(_cuda_default ON)
endif()
option(VDBMARCH_CUDA "Build the CUDA backend" ${_cuda_default})
if(VDBMARCH_CUDA)
  # 90-real: device code for H100/H200 only, no PTX beside it (only other architectures would
  # compile it; with it the CLI was 60 MB, without 40 MB).
  set(CMAKE_CUDA_ARCHITECTURES 90-real CACHE STRING "CUDA architectures (90: H100/H200)")
  set(CMAKE_CUDA_STANDARD 17)
  set(CMAKE_CUDA_STANDARD_REQUIRED ON)
  enable_language(CUDA)
  find_package(CUDAToolkit REQUIRED)
endif()

# The Python module: on where pybind11 and the interpreter's headers are found. Debian's
# pybind11-dev and python3-numpy serve /usr/bin/python3, not a pyenv or venv first in PATH.
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3)
endif()
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 CONFIG QUIET)
option(VDBMARCH_PYTHON "Build the Python module (pybind11)" ${pybind11_FOUND})
if(VDBMARCH_PYTHON)
  # The static libraries go into the module, a shared object, as well as into the executables.
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
endif()

# Rendering over MPI ranks (cli/distributed.cpp): on where Open MPI (or another MPI) is found.
find_package(MPI COMPONENTS CXX QUIET)
option(VDBMARCH_MPI "Build the render command over MPI ranks" ${MPI_CXX_FOUND})

# Floors, lowest first: core < mesh < density < march, volume < cli, bench, tests, python.
add_subdirectory(core)
add_subdirectory(mesh)
add_subdirectory(density)
add_subdirectory(march)
add_subdirectory(volume)
add_subdirectory(cli)
if(VDBMARCH_BENCH)
  add_subdirectory(bench)
endif()
if(VDBMARCH_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(VDBMARCH_FUZZ)
  add_subdirectory(fuzz)
endif()
if(VDBMARCH_PYTHON)
  add_subdirectory(python)
endif()
