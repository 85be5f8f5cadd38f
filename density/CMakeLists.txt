# Density fields are header-only functors (host and device); the target carries their include
# path so that every user names one dependency.
add_library(vdbmarch_density INTERFACE)
target_include_directories(vdbmarch_density INTERFACE ${PROJECT_SOURCE_DIR})
