add_library(vdbmarch_march STATIC render_cpu.cpp)
target_include_directories(vdbmarch_march PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(vdbmarch_march PUBLIC vdbmarch_density TBB::tbb)
