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
endif()
