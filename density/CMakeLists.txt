# Density fields are header-only functors (host and device); the target carries their include
# path so that every user names one dependency.
add_library(vdbmarch_density INTERFACE)
target_include_directories(vdbmarch_density INTERFACE ${PROJECT_SOURCE_DIR})
# Samples a grid march reads at once (density/grid.h, BasicGridSampler): 1, 2 or 4.
set(VDBMARCH_READ_AHEAD 1 CACHE STRING "grid samples a ray march reads at once (1, 2, 4)")
set_property(CACHE VDBMARCH_READ_AHEAD PROPERTY STRINGS 1 2 4)
target_compile_definitions(vdbmarch_density INTERFACE VDBM_READ_AHEAD=${VDBMARCH_READ_AHEAD})
