# The Python module `keysmith` (pybind11, for Debian's python3, which is also
# the Python of Debian's Blender 3.4): the public API (include/keysmith/) with
# numpy arrays in and out. The library is linked in statically, so the module
# is one file: PYTHONPATH at its folder (build/python, or the installed
# dist-packages) is all it needs. Skipped, with a message, without
# pybind11-dev.
# Debian's interpreter, not whichever python3 comes first on the PATH.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 COMPONENTS Interpreter Development.Module)
find_package(pybind11 2.10 CONFIG QUIET)
if(NOT pybind11_FOUND OR NOT Python3_FOUND)
  message(STATUS "keysmith: no Python module (install pybind11-dev and python3-dev)")
  return()
endif()
pybind11_add_module(keysmith_python MODULE keysmith_module.cpp)
target_link_libraries(keysmith_python PRIVATE keysmith_core)
target_compile_options(keysmith_python PRIVATE ${KEYSMITH_WARNINGS})
set_target_properties(keysmith_python PROPERTIES OUTPUT_NAME keysmith LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python)
set(KEYSMITH_PYTHON_DIR ${CMAKE_INSTALL_LIBDIR}/python3/dist-packages CACHE STRING
    "where the Python module is installed, under the prefix (Debian's layout)")
install(TARGETS keysmith_python LIBRARY DESTINATION ${KEYSMITH_PYTHON_DIR} COMPONENT python)
