# The instruction set every target is compiled for (COGDRIVE_ARCH, set in CMakeLists.txt).
# Sets COGDRIVE_ARCH_FLAGS (cached: tools/run_bench.sh prints it) and adds it to every target.
#   auto  -> -march=x86-64-v3 if the compiler accepts it and this machine runs it, else none
#   none  -> the compiler's default (portable to any x86-64, or any CPU of the target)
#   VALUE -> -march=VALUE, checked only by the compiler
include(CheckCXXCompilerFlag)
include(CheckCXXSourceRuns)

set(_arch_flags "")
if(COGDRIVE_ARCH STREQUAL "auto")
  if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$" AND NOT CMAKE_CROSSCOMPILING)
    check_cxx_compiler_flag(-march=x86-64-v3 COGDRIVE_COMPILER_HAS_X86_64_V3)
    if(COGDRIVE_COMPILER_HAS_X86_64_V3)
      # The level as the CPU reports it (GCC >= 12, clang >= 16); a compiler without the
      # builtin fails to compile this and the build stays portable.
      check_cxx_source_runs([=[
        int main() { __builtin_cpu_init(); return __builtin_cpu_supports("x86-64-v3") ? 0 : 1; }
      ]=] COGDRIVE_HOST_RUNS_X86_64_V3)
      if(COGDRIVE_HOST_RUNS_X86_64_V3)
        set(_arch_flags -march=x86-64-v3)
      endif()
    endif()
  endif()
elseif(NOT COGDRIVE_ARCH STREQUAL "none")
  check_cxx_compiler_flag(-march=${COGDRIVE_ARCH} COGDRIVE_COMPILER_HAS_ARCH_${COGDRIVE_ARCH})
  if(NOT COGDRIVE_COMPILER_HAS_ARCH_${COGDRIVE_ARCH})
    message(FATAL_ERROR "COGDRIVE_ARCH=${COGDRIVE_ARCH}: the compiler does not accept "
                        "-march=${COGDRIVE_ARCH} (expected auto, none or a -march value it knows)")
  endif()
  set(_arch_flags -march=${COGDRIVE_ARCH})
endif()

set(COGDRIVE_ARCH_FLAGS "${_arch_flags}" CACHE INTERNAL "the -march flag every target uses")
if(_arch_flags)
  add_compile_options(${_arch_flags})
  message(STATUS "cogdrive: instruction set ${_arch_flags} (COGDRIVE_ARCH=${COGDRIVE_ARCH})")
else()
  message(STATUS "cogdrive: the compiler's default instruction set (COGDRIVE_ARCH=${COGDRIVE_ARCH})")
endif()
