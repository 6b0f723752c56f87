# libFuzzer targets (clang only): tools/fuzz.sh configures build-fuzz with clang and runs them.
foreach(target parquet av2_map interaction_csv lanelet2_osm)
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_link_libraries(fuzz_${target} PRIVATE cogdrive::io)
  target_compile_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
endforeach()
