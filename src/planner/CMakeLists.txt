cogdrive_module(planner
  SOURCES src/tree_qp.cpp src/ipopt_qp.cpp src/problem.cpp src/vehicle.cpp src/safety.cpp
          src/reference_path.cpp src/planner.cpp src/scenes.cpp src/scenario_problem.cpp
  DEPS cogdrive::core cogdrive::map Eigen3::Eigen PkgConfig::IPOPT)
# The real-data test (test/av2_plan_test.cpp) reads AV2 scenes and forecasts them.
if(TARGET cogdrive_planner_tests)
  target_link_libraries(cogdrive_planner_tests PRIVATE cogdrive::io cogdrive::predict)
endif()
