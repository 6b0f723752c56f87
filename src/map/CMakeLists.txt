cogdrive_module(map
  SOURCES src/map.cpp src/polyline.cpp src/lane_graph.cpp src/drivable_surface.cpp
  DEPS cogdrive::core)
