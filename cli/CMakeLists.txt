# The scene reader and image writers are a library so the tests can use them; `vdbmarch` is the
# executable. Only this folder links OpenImageIO, and only when it is found.
add_library(vdbmarch_cli STATIC scene.cpp image_io.cpp progress.cpp chart.cpp sweep.cpp)
target_include_directories(vdbmarch_cli PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(vdbmarch_cli PUBLIC vdbmarch_march vdbmarch_volume vdbmarch_mesh nlohmann_json::nlohmann_json OpenEXR::OpenEXR)
if(VDBMARCH_PNG)
  find_package(OpenImageIO CONFIG QUIET)
  if(OpenImageIO_FOUND)
    # Debian's OpenImageIO config names /usr/include/opencv4 even when OpenCV's headers are not
    # installed; keep only the include folders that exist.
    get_target_property(_oiio_inc OpenImageIO::OpenImageIO INTERFACE_INCLUDE_DIRECTORIES)
    set(_oiio_kept)
    foreach(_dir IN LISTS _oiio_inc)
      if(EXISTS "${_dir}")
        list(APPEND _oiio_kept "${_dir}")
      endif()
    endforeach()
    set_target_properties(OpenImageIO::OpenImageIO PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_oiio_kept}")
    target_link_libraries(vdbmarch_cli PRIVATE OpenImageIO::OpenImageIO)
    target_compile_definitions(vdbmarch_cli PRIVATE VDBMARCH_HAVE_OIIO)
  else()
    message(STATUS "OpenImageIO not found: PNG previews disabled")
  endif()
endif()

add_executable(vdbmarch main.cpp)
target_link_libraries(vdbmarch PRIVATE vdbmarch_cli CLI11::CLI11)
target_compile_definitions(vdbmarch PRIVATE VDBMARCH_VERSION="${PROJECT_VERSION}")
