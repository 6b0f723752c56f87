add_executable(cogdrive main.cpp commands.cpp)
target_link_libraries(cogdrive PRIVATE cogdrive::io cogdrive::viz CLI11::CLI11 nlohmann_json::nlohmann_json)
