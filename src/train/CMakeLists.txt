# Training loop of the learned model (`cogdrive train`). Reuses the model's precompiled
# torch header.
cogdrive_module(train
  SOURCES src/train.cpp src/loss_plot.cpp src/distributed.cpp src/feature_store.cpp src/launch.cpp
  DEPS cogdrive::model cogdrive::io cogdrive::viz nlohmann_json::nlohmann_json)
target_precompile_headers(cogdrive_train REUSE_FROM cogdrive_model)
