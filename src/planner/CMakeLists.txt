cogdrive_module(planner
  SOURCES src/tree_qp.cpp src/ipopt_qp.cpp src/problem.cpp src/vehicle.cpp src/safety.cpp
          src/reference_path.cpp src/planner.cpp src/mode_tree.cpp src/sqp_model.cpp
          src/sqp_step.cpp src/fallback.cpp src/scenario_problem.cpp
  DEPS cogdrive::core cogdrive::map Eigen3::Eigen PkgConfig::IPOPT)
# Test fixtures (small constructed scenes, testing/): for the tests and the benchmark only.
add_library(cogdrive_planner_testing STATIC testing/scenes.cpp)
add_library(cogdrive::planner_testing ALIAS cogdrive_planner_testing)
target_include_directories(cogdrive_planner_testing PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/testing/include)
target_link_libraries(cogdrive_planner_testing PUBLIC cogdrive_planner)
set_property(GLOBAL APPEND PROPERTY COGDRIVE_TEST_LIBS cogdrive_planner_testing)
# The real-data test (test/av2_plan_test.cpp) reads AV2 scenes and forecasts them.
if(TARGET cogdrive_planner_tests)
  target_link_libraries(cogdrive_planner_tests PRIVATE cogdrive::io cogdrive::predict cogdrive_planner_testing)
endif()
