# Torch-free feature extraction: Scenario -> token arrays, k-NN edges, targets, mode labels.
cogdrive_module(features
  SOURCES src/scene_features.cpp
  DEPS cogdrive::core cogdrive::map)
