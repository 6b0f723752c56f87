# libFuzzer targets (clang only): tools/fuzz.sh configures build-fuzz with clang and runs them.
foreach(target parquet av2_map interaction_csv lanelet2_osm)
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_link_libraries(fuzz_${target} PRIVATE cogdrive::io)
  target_compile_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
endforeach()
# Seeds that reach the LIST paths (tools/fuzz.sh runs it before fuzz_parquet).
add_executable(make_parquet_seeds make_parquet_seeds.cpp)
target_link_libraries(make_parquet_seeds PRIVATE cogdrive::io)
