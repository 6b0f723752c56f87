cogdrive_module(map
  SOURCES src/map.cpp src/polyline.cpp src/lane_graph.cpp
  DEPS cogdrive::core)
