cmake_minimum_required(VERSION 3.18)
project(cogdrive LANGUAGES CXX VERSION 0.1.0)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

option(COGDRIVE_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(COGDRIVE_BUILD_TESTS "Build the test binary" ON)
option(COGDRIVE_BUILD_BENCH "Build the benchmarks" ON)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

add_compile_options(-Wall -Wextra -Wno-unused-parameter)
if(COGDRIVE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# Where the shared real data lives (tests and benchmarks read it; never copied here).
set(COGDRIVE_SHARED_DATA "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH "shared data folder")

include(cmake/Dependencies.cmake)
include(cmake/CogdriveModule.cmake)

add_subdirectory(src/core)
add_subdirectory(src/map)
add_subdirectory(src/io)
add_subdirectory(src/viz)
add_subdirectory(apps/cogdrive)

if(COGDRIVE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(COGDRIVE_BUILD_BENCH)
  add_subdirectory(bench)
endif()
