add_executable(cogdrive main.cpp cli.cpp commands.cpp commands_plan.cpp commands_sim.cpp)
target_link_libraries(cogdrive PRIVATE cogdrive::io cogdrive::eval cogdrive::generate cogdrive::viz cogdrive::sim cogdrive::planner cogdrive::predict CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_definitions(cogdrive PRIVATE COGDRIVE_SHARED_DATA="${COGDRIVE_SHARED_DATA}"
  COGDRIVE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
if(TARGET cogdrive_train)
  # The learned model: `train`, `predict` and `eval --model` (torch-free headers only).
  target_sources(cogdrive PRIVATE cli_model.cpp)
  target_link_libraries(cogdrive PRIVATE cogdrive::train cogdrive::model)
  target_compile_definitions(cogdrive PRIVATE COGDRIVE_HAVE_TORCH)
endif()
