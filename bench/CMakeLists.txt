# The render benchmark driver: no OpenImageIO, so it can be carried to the GPU machine.
add_executable(vdbmarch_bench render_bench.cpp)
target_link_libraries(vdbmarch_bench PRIVATE vdbmarch_march vdbmarch_volume)
