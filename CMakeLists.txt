cmake_minimum_required(VERSION 3.22)
project(vdbmarch VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB)

option(VDBMARCH_PNG "PNG previews through OpenImageIO (cli only)" ON)
option(VDBMARCH_TESTS "Build the tests" ON)
option(VDBMARCH_BENCH "Build the benchmarks" ON)

find_package(TBB REQUIRED)
find_package(OpenEXR REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)

add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-Wall> $<$<COMPILE_LANGUAGE:CXX>:-Wextra>)

add_subdirectory(density)
add_subdirectory(march)
add_subdirectory(cli)
if(VDBMARCH_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
