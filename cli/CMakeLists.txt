# The scene reader and image writers are a library so the tests can use them; `vdbmarch` is the
# executable. PNG previews go through libpng (one small library; OpenImageIO would load ~150
# shared libraries, 0.4 s a run, for every render).
add_library(vdbmarch_cli STATIC scene.cpp run.cpp layers.cpp image_io.cpp outputs.cpp progress.cpp chart.cpp charts.cpp sweep.cpp
  work_estimate.cpp)
target_include_directories(vdbmarch_cli PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(vdbmarch_cli PUBLIC vdbmarch_march vdbmarch_volume vdbmarch_mesh nlohmann_json::nlohmann_json OpenEXR::OpenEXR
  PNG::PNG)
# Over MPI ranks (cli/distributed.cpp) where the build has MPI, else refused where a launcher
# started several ranks (cli/distributed_none.cpp).
if(VDBMARCH_MPI)
  add_executable(vdbmarch main.cpp frame.cpp distributed.cpp)
  target_link_libraries(vdbmarch PRIVATE vdbmarch_cli CLI11::CLI11 MPI::MPI_CXX)
else()
  add_executable(vdbmarch main.cpp frame.cpp distributed_none.cpp)
  target_link_libraries(vdbmarch PRIVATE vdbmarch_cli CLI11::CLI11)
endif()
target_compile_definitions(vdbmarch PRIVATE VDBMARCH_VERSION="${PROJECT_VERSION}")
