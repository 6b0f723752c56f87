// cogdrive/model/checkpoint.h — checkpoint I/O: model weights, optimizer state, step, RNG
// states and the resolved config in one LibTorch archive, written atomically (temporary +
// rename, core/file_util.h) so a crash never leaves a half-written checkpoint.
#pragma once

#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include <optional>
#include <string>

#include "cogdrive/model/config.h"
#include "cogdrive/model/network.h"

namespace cogdrive::model {

struct CheckpointState {
  int64_t step = 0;
  std::string config_json;     // the resolved experiment config (ordered JSON text)
  std::string host_rng_state;  // e.g. the shuffling engine's state (operator<< text)
  torch::Tensor torch_rng_state;  // torch's default CPU generator state (may be undefined)
};

// Writes `path`. optimizer may be null (inference-only checkpoints). Throws cogdrive::Error
// naming the path on failure.
void SaveCheckpoint(const std::string& path, CogDriveNet& net, torch::optim::Optimizer* optimizer,
                    const CheckpointState& state);

struct LoadedModel {
  CogDriveNet net{nullptr};
  ModelConfig config;
  CheckpointState state;
};
// Rebuilds the network from the config stored in the checkpoint, loads its weights and moves
// it to `device`. Throws cogdrive::Error naming the path when it is missing or not a CogDrive
// checkpoint, ConfigError when its config is invalid.
LoadedModel LoadModel(const std::string& path, const torch::Device& device);
// Loads the optimizer state of a checkpoint into `optimizer` (same parameter layout).
void LoadOptimizerState(const std::string& path, torch::optim::Optimizer& optimizer);

// "cpu" or "cuda" / "cuda:N" -> device. Throws ConfigError("--device", ...) for an unknown
// name or when CUDA is requested but not available in this build / on this machine.
torch::Device ResolveDevice(const std::string& name);

}  // namespace cogdrive::model
