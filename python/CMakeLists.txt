# The Python module `vdbmarch` (pybind11): importable from this folder of the build tree
# (PYTHONPATH=build/python); `cmake --install` puts it in the interpreter's platform
# site-packages. Its tests run the build's module with pytest.
pybind11_add_module(vdbmarch_python module.cpp)
set_target_properties(vdbmarch_python PROPERTIES OUTPUT_NAME vdbmarch)
target_link_libraries(vdbmarch_python PRIVATE vdbmarch_cli)
execute_process(
  COMMAND ${Python_EXECUTABLE} -c "import sysconfig; print(sysconfig.get_path('platlib'))"
  OUTPUT_VARIABLE _site OUTPUT_STRIP_TRAILING_WHITESPACE)
install(TARGETS vdbmarch_python LIBRARY DESTINATION ${_site})
if(VDBMARCH_TESTS)
  add_test(NAME python.pytest
    COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set_tests_properties(python.pytest PROPERTIES ENVIRONMENT
    "PYTHONPATH=${CMAKE_CURRENT_BINARY_DIR};VDBMARCH_EXE=$<TARGET_FILE:vdbmarch>;VDBMARCH_DATA=${PROJECT_SOURCE_DIR}/data")
endif()
