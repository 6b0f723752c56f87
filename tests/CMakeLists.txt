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
