cogdrive_module(predict
  SOURCES src/registry.cpp src/route_completion.cpp src/parked.cpp src/baseline_util.cpp src/constant_velocity.cpp src/lane_following.cpp src/scene_prediction.cpp
  DEPS cogdrive::core cogdrive::map)
