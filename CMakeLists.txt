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
# Position-independent code everywhere: the static module libraries also link into the
# Python extension (python/), a shared object.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(COGDRIVE_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(COGDRIVE_BUILD_TESTS "Build the test binary" ON)
option(COGDRIVE_BUILD_BENCH "Build the benchmarks" ON)
option(COGDRIVE_FUZZ "Build the libFuzzer targets (clang)" OFF)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

add_compile_options(-Wall -Wextra -Wno-unused-parameter)
# No contraction of a*b+c into FMA by the compiler: a build for another instruction set
# gives the same sums in the same order (the ISO mode's default, kept explicit).
add_compile_options(-ffp-contract=off)

# Instruction set: auto, none or a -march value (cmake/Arch.cmake says what each does;
# docs/BENCHMARKS.md *Instruction set* what it measured).
set(COGDRIVE_ARCH "auto" CACHE STRING "instruction set: auto, none, or a -march value")
include(cmake/Arch.cmake)
if(COGDRIVE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(COGDRIVE_FUZZ)
  # Coverage feedback from the libraries too, not only from the fuzz targets' own files.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

# Where the shared real data lives (tests and benchmarks read it; never copied here).
set(COGDRIVE_SHARED_DATA "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH "shared data folder")

include(cmake/Dependencies.cmake)
include(cmake/CogdriveModule.cmake)

add_subdirectory(src/core)
add_subdirectory(src/map)
add_subdirectory(src/planner)
add_subdirectory(src/io)
add_subdirectory(src/predict)
add_subdirectory(src/eval)
add_subdirectory(src/generate)
add_subdirectory(src/viz)
add_subdirectory(src/sim)
add_subdirectory(src/features)
if(COGDRIVE_HAVE_TORCH)
  add_subdirectory(src/model)
  add_subdirectory(src/train)
endif()
add_subdirectory(apps/cogdrive)
option(COGDRIVE_PYTHON "Build the Python package (pybind11)" ON)
if(COGDRIVE_PYTHON)
  add_subdirectory(python)
endif()

if(COGDRIVE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(COGDRIVE_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(COGDRIVE_FUZZ)
  add_subdirectory(fuzz)
endif()
