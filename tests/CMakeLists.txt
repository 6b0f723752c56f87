# One test binary for all torch-free modules (few binaries: faster builds on 2 cores).
get_property(_sources GLOBAL PROPERTY COGDRIVE_TEST_SOURCES)
get_property(_libs GLOBAL PROPERTY COGDRIVE_TEST_LIBS)
add_executable(cogdrive_tests ${_sources} test_main.cpp)
target_link_libraries(cogdrive_tests PRIVATE ${_libs} GTest::gtest)
target_include_directories(cogdrive_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(cogdrive_tests PRIVATE
  COGDRIVE_SHARED_DATA="${COGDRIVE_SHARED_DATA}"
  COGDRIVE_CLI="$<TARGET_FILE:cogdrive>")
add_dependencies(cogdrive_tests cogdrive)
include(GoogleTest)
gtest_discover_tests(cogdrive_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

# The Python package (python/): pytest over the real scenes, the examples, the offline
# `pip install .` into a virtual environment. Needs Debian's python3-pytest and numpy
# (python3-matplotlib for the plotting example).
if(COGDRIVE_PYTHON_DIR)
  set(_py_env PYTHONPATH=${COGDRIVE_PYTHON_DIR} COGDRIVE_CLI=$<TARGET_FILE:cogdrive>
      COGDRIVE_SHARED_DATA=${COGDRIVE_SHARED_DATA} COGDRIVE_BUILD_DIR=${CMAKE_BINARY_DIR} OPENBLAS_NUM_THREADS=1)
  foreach(_t scenes forecast_eval plan_sim install readme)
    add_test(NAME python.${_t}
             COMMAND ${COGDRIVE_PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python/test_${_t}.py)
    # One lock for every test that imports the build tree's package: python.install's
    # `pip install` rebuilds the Python targets in this build folder, and an import at that
    # moment failed (python.example.plan_and_simulate in 0.04 s, once in a -j2 run).
    set_tests_properties(python.${_t} PROPERTIES ENVIRONMENT "${_py_env}" TIMEOUT 600
                         RESOURCE_LOCK cogdrive_python_package)
  endforeach()
  if(TARGET cogdrive_model)  # the examples use the shipped model
  set(_scene ${COGDRIVE_SHARED_DATA}/av2/624a047f-598b-4d2f-ba4b-27e6699896dc)
  set(_ex_out ${CMAKE_BINARY_DIR}/examples_out)
  add_test(NAME python.example.plot_scene
           COMMAND ${COGDRIVE_PYTHON_EXECUTABLE} ${PROJECT_SOURCE_DIR}/examples/plot_scene.py ${_scene} ${_ex_out}/scene.png)
  add_test(NAME python.example.predict_and_score
           COMMAND ${COGDRIVE_PYTHON_EXECUTABLE} ${PROJECT_SOURCE_DIR}/examples/predict_and_score.py ${COGDRIVE_SHARED_DATA}/av2)
  add_test(NAME python.example.plan_and_simulate
           COMMAND ${COGDRIVE_PYTHON_EXECUTABLE} ${PROJECT_SOURCE_DIR}/examples/plan_and_simulate.py ${_scene} ${_ex_out})
  set_tests_properties(python.example.plot_scene python.example.predict_and_score python.example.plan_and_simulate
                       PROPERTIES ENVIRONMENT "${_py_env}" TIMEOUT 600 RESOURCE_LOCK cogdrive_python_package)
  endif()
endif()

# The AV2 submission decoded without the project's reader (tests/python): under pytest
# where a python3 has it (Debian's /usr/bin/python3 with python3-pytest), else as a script.
find_program(COGDRIVE_PYTHON3 NAMES python3)
set(_python_test "")
foreach(_py ${COGDRIVE_PYTHON3} /usr/bin/python3)
  if(_python_test STREQUAL "" AND EXISTS "${_py}")
    execute_process(COMMAND "${_py}" -c "import pytest" RESULT_VARIABLE _no_pytest OUTPUT_QUIET ERROR_QUIET)
    if(_no_pytest EQUAL 0)
      set(_python_test "${_py};-m;pytest;-q;-p;no:cacheprovider")
    endif()
  endif()
endforeach()
if(_python_test STREQUAL "" AND COGDRIVE_PYTHON3)
  set(_python_test "${COGDRIVE_PYTHON3}")
endif()
if(NOT _python_test STREQUAL "")
  add_test(NAME SubmissionPythonDecode
           COMMAND ${_python_test} ${CMAKE_CURRENT_SOURCE_DIR}/python/test_submission_decode.py)
  set_tests_properties(SubmissionPythonDecode PROPERTIES
    ENVIRONMENT "COGDRIVE_CLI=$<TARGET_FILE:cogdrive>;COGDRIVE_SHARED_DATA=${COGDRIVE_SHARED_DATA}"
    TIMEOUT 300)
  # tools/planner_study.py, ensemble_nms.py and slow_cycles.py against hand-computed results (no build products needed).
  add_test(NAME ToolsByHand COMMAND ${_python_test} ${CMAKE_CURRENT_SOURCE_DIR}/python/test_tools.py)
  set_tests_properties(ToolsByHand PROPERTIES TIMEOUT 60)
endif()

# Every script in tools/ parses (bash -n): `make bench`, `make check-all` and the studies
# run them, and no other test does.
file(GLOB _tool_scripts CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tools/*.sh)
add_test(NAME tools.shell_syntax
         COMMAND bash -c "for f in \"$@\"; do bash -n \"$f\" || exit 1; done" tools.shell_syntax ${_tool_scripts})
set_tests_properties(tools.shell_syntax PROPERTIES TIMEOUT 30)

# Every shell command of README.md's code blocks runs as written (a few shortened or
# skipped, each with its reason in the script) from a scratch checkout beside the shared
# data. Skipped (77) when this build's cogdrive has no model support. Minutes: closed-loop
# runs, SUMO generation, short training runs; serial, since it loads both cores.
if(COGDRIVE_PYTHON3 OR EXISTS /usr/bin/python3)
  set(_readme_python ${COGDRIVE_PYTHON3})
  if(NOT _readme_python)
    set(_readme_python /usr/bin/python3)
  endif()
  add_test(NAME readme.commands
           COMMAND ${_readme_python} ${CMAKE_CURRENT_SOURCE_DIR}/readme_commands.py --cli $<TARGET_FILE:cogdrive>
                   --source ${PROJECT_SOURCE_DIR} --data ${COGDRIVE_SHARED_DATA})
  set_tests_properties(readme.commands PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 1800 RUN_SERIAL TRUE)
endif()
