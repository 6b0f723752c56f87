# The `cogdrive` Python package: the pybind11 extension _cogdrive over the C++ libraries and
# the pure-Python part (python/cogdrive/*.py), assembled in ${CMAKE_BINARY_DIR}/python so
# `PYTHONPATH=build/python python3 -c "import cogdrive"` works from the build tree.
# `python3 -m pip install .` builds the same through python/cogdrive_build.py.
# Debian's interpreter by default: its numpy and pytest come with the Makefile's packages (a
# python3 earlier on PATH, e.g. pyenv's, has neither); -DPython3_EXECUTABLE=... overrides.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "the Python the package is built for")
endif()
find_package(Python3 COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG QUIET)
if(NOT Python3_FOUND OR NOT pybind11_FOUND)
  message(STATUS "cogdrive: pybind11 or the Python headers not found: no Python package "
                 "(Debian: pybind11-dev python3-dev)")
  return()
endif()
set(_pkg ${CMAKE_BINARY_DIR}/python/cogdrive)
pybind11_add_module(_cogdrive MODULE src/module.cpp src/forecast.cpp src/planning.cpp)
target_link_libraries(_cogdrive PRIVATE cogdrive::io cogdrive::eval cogdrive::planner cogdrive::predict
                                        cogdrive::sim cogdrive::viz)
target_compile_definitions(_cogdrive PRIVATE COGDRIVE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
if(TARGET cogdrive_model)
  target_link_libraries(_cogdrive PRIVATE cogdrive::model)
  target_compile_definitions(_cogdrive PRIVATE COGDRIVE_HAVE_TORCH)
endif()
set_target_properties(_cogdrive PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${_pkg})
file(GLOB _py CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cogdrive/*.py)
set(_copied "")
foreach(f ${_py})
  get_filename_component(_name ${f} NAME)
  add_custom_command(OUTPUT ${_pkg}/${_name} COMMAND ${CMAKE_COMMAND} -E copy_if_different ${f} ${_pkg}/${_name}
                     DEPENDS ${f} VERBATIM)
  list(APPEND _copied ${_pkg}/${_name})
endforeach()
add_custom_target(cogdrive_python ALL DEPENDS ${_copied} _cogdrive)
set(COGDRIVE_PYTHON_DIR ${CMAKE_BINARY_DIR}/python PARENT_SCOPE)
set(COGDRIVE_PYTHON_EXECUTABLE ${Python3_EXECUTABLE} PARENT_SCOPE)
