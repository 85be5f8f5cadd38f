# The ground floor: host/device vocabulary (hostdev.h, math.h, names.h), the CUDA check macro
# (cuda_check.h, for .cu files), blackbody colours, the isolated reader and large buffers on huge
# pages (huge_pages.h). Includes nothing of ours.
add_library(vdbmarch_core STATIC isolate.cpp blackbody.cpp huge_pages.cpp)
target_include_directories(vdbmarch_core PUBLIC ${PROJECT_SOURCE_DIR})
