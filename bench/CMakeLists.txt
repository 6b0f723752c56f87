# Google Benchmark targets; `make bench` runs them and prints a table (tools/run_bench.sh).
add_executable(cogdrive_bench bench_io.cpp)
target_link_libraries(cogdrive_bench PRIVATE cogdrive::io cogdrive::map benchmark::benchmark)
target_compile_definitions(cogdrive_bench PRIVATE COGDRIVE_SHARED_DATA="${COGDRIVE_SHARED_DATA}")

# Planner: tree QP solver vs Ipopt on identical problems (K = 1, 3, 6; 30/50/60 steps).
add_executable(cogdrive_bench_planner bench_planner.cpp)
target_link_libraries(cogdrive_bench_planner PRIVATE cogdrive::planner cogdrive::planner_testing benchmark::benchmark)

# The learned model: inference per scene (32/64/128 agents, 80/160/320 lane segments), one
# scene and batched, feature extraction, training scenes/s.
if(TARGET cogdrive_model)
  add_executable(cogdrive_bench_model bench_model.cpp)
  target_link_libraries(cogdrive_bench_model PRIVATE cogdrive::model benchmark::benchmark)
  target_precompile_headers(cogdrive_bench_model REUSE_FROM cogdrive_model)
  # The shared header was compiled as a library's (-fPIC): compile this executable alike.
  set_target_properties(cogdrive_bench_model PROPERTIES POSITION_INDEPENDENT_CODE OFF)
  target_compile_options(cogdrive_bench_model PRIVATE -fPIC)
endif()

# Closed loop: a 6 s run (60 cycles of predict + plan) of a real AV2 scene, time split per cycle.
add_executable(cogdrive_bench_sim bench_sim.cpp)
target_link_libraries(cogdrive_bench_sim PRIVATE cogdrive::sim cogdrive::io cogdrive::predict cogdrive::generate benchmark::benchmark)
target_include_directories(cogdrive_bench_sim PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_compile_definitions(cogdrive_bench_sim PRIVATE COGDRIVE_SHARED_DATA="${COGDRIVE_SHARED_DATA}"
                                                    COGDRIVE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The real-scene table runs the shipped model when the build has model support.
if(TARGET cogdrive_model)
  target_link_libraries(cogdrive_bench_sim PRIVATE cogdrive::model)
  target_compile_definitions(cogdrive_bench_sim PRIVATE COGDRIVE_HAVE_TORCH=1)
endif()
