cogdrive_module(sim
  SOURCES src/agents.cpp src/batch.cpp src/closed_loop.cpp src/metrics.cpp src/plan_step.cpp src/plan_report.cpp src/batch_config.cpp src/render.cpp
  DEPS cogdrive::core cogdrive::map cogdrive::io cogdrive::planner cogdrive::predict cogdrive::viz nlohmann_json::nlohmann_json)
if(TARGET cogdrive_sim_tests)
  target_link_libraries(cogdrive_sim_tests PRIVATE cogdrive::io cogdrive::planner_testing)
endif()
