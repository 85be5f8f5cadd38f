# Density fields as host/device functors (headers: procedural kinds, the NanoVDB grid field,
# majorant cells and their iterator) and the builders of a grid's majorant and brick tables.
add_library(vdbmarch_density STATIC grid_tables.cpp)
target_link_libraries(vdbmarch_density PUBLIC vdbmarch_core vdbmarch_mesh TBB::tbb)
