cogdrive_module(sim
  SOURCES src/agents.cpp src/batch.cpp src/closed_loop.cpp src/metrics.cpp src/plan_step.cpp src/plan_report.cpp
          src/batch_config.cpp src/render.cpp src/sumo_agents.cpp
  DEPS cogdrive::core cogdrive::map cogdrive::io cogdrive::generate cogdrive::planner cogdrive::predict cogdrive::viz
       nlohmann_json::nlohmann_json)
if(COGDRIVE_HAVE_LIBSUMO)
  # Private: only sumo_agents.cpp includes libsumo (COGDRIVE_HAVE_LIBSUMO selects its body).
  target_link_libraries(cogdrive_sim PRIVATE libsumo_dep)
endif()
if(TARGET cogdrive_sim_tests)
  target_link_libraries(cogdrive_sim_tests PRIVATE cogdrive::io cogdrive::planner_testing)
endif()
