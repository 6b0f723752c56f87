cogdrive_module(eval
  SOURCES src/metrics.cpp src/predictions_json.cpp src/submission.cpp src/evaluate.cpp src/parts.cpp src/report.cpp src/calibration_plot.cpp
  DEPS cogdrive::predict cogdrive::io cogdrive::viz nlohmann_json::nlohmann_json)
