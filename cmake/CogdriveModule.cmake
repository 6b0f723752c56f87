# cogdrive_module(NAME SOURCES ... DEPS ...)
#   Library target cogdrive_<NAME> (alias cogdrive::<NAME>) with public headers in
#   src/<NAME>/include and private sources in src/<NAME>/src. Test sources in
#   src/<NAME>/test/*.cpp are collected into the single test binary (tests/CMakeLists.txt).
#   With -DCOGDRIVE_MODULE_TESTS=ON each module also gets cogdrive_<NAME>_tests (for working
#   on one module while others are incomplete).
option(COGDRIVE_MODULE_TESTS "Also build one test binary per module" OFF)
set_property(GLOBAL PROPERTY COGDRIVE_TEST_SOURCES "")
set_property(GLOBAL PROPERTY COGDRIVE_TEST_LIBS "")
function(cogdrive_module NAME)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_library(cogdrive_${NAME} STATIC ${ARG_SOURCES})
  add_library(cogdrive::${NAME} ALIAS cogdrive_${NAME})
  target_include_directories(cogdrive_${NAME} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                              PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_link_libraries(cogdrive_${NAME} PUBLIC ${ARG_DEPS})
  file(GLOB _tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test/*.cpp)
  # Only modules with tests join the single test binary, so it links what they need and no
  # more (the torch modules keep their tests in torch_test/ and stay out of it).
  if(_tests)
    set_property(GLOBAL APPEND PROPERTY COGDRIVE_TEST_SOURCES ${_tests})
    set_property(GLOBAL APPEND PROPERTY COGDRIVE_TEST_LIBS cogdrive_${NAME})
  endif()
  if(COGDRIVE_MODULE_TESTS AND COGDRIVE_BUILD_TESTS AND _tests)
    add_executable(cogdrive_${NAME}_tests ${_tests} ${PROJECT_SOURCE_DIR}/tests/test_main.cpp)
    target_link_libraries(cogdrive_${NAME}_tests PRIVATE cogdrive_${NAME} GTest::gtest)
    target_include_directories(cogdrive_${NAME}_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests)
    target_compile_definitions(cogdrive_${NAME}_tests PRIVATE
      COGDRIVE_SHARED_DATA="${COGDRIVE_SHARED_DATA}" COGDRIVE_CLI="")
  endif()
endfunction()
