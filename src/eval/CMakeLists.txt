cogdrive_module(eval
  SOURCES src/metrics.cpp src/predictions_json.cpp src/evaluate.cpp src/report.cpp
  DEPS cogdrive::predict cogdrive::io nlohmann_json::nlohmann_json)
