# The Python module `ugs` (pybind11 from Debian): maps, renders as numpy
# arrays, the Localizer, Q.json / R.json. Linked from the runtime's static
# archives (position-independent), so the module is one file with no
# libugs_*.so beside it. docs/python.md; tests in tests/python (pytest).
#
# Debian's pybind11 pairs with Debian's Python (python3-dev, python3-numpy):
# prefer /usr/bin/python3 over an interpreter earlier on PATH (pyenv), whose
# headers and numpy the module would not match. -DPython_EXECUTABLE=...
# overrides.
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The Python the module is built for")
endif()
find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 2.10 CONFIG REQUIRED)

pybind11_add_module(ugs_python
  src/bind_formats.cc src/bind_localizer.cc src/bind_map.cc src/module.cc src/numpy_convert.cc)
set_target_properties(ugs_python PROPERTIES OUTPUT_NAME ugs LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python)
target_include_directories(ugs_python PRIVATE src)
target_include_directories(ugs_python SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(ugs_python PRIVATE ugs_localizer ugs_render ugs_formats ${OpenCV_LIBS})

# Where `cmake --install` puts it: Debian's layout below the prefix
# (PYTHONPATH=PREFIX/lib/python3/dist-packages).
set(UGS_PYTHON_INSTALL_DIR lib/python3/dist-packages CACHE STRING "Install folder of the Python module, below the prefix")
install(TARGETS ugs_python LIBRARY DESTINATION ${UGS_PYTHON_INSTALL_DIR})
# The interpreter the tests run it with (tests/CMakeLists.txt).
set(UGS_PYTHON_EXECUTABLE ${Python_EXECUTABLE} CACHE INTERNAL "")
