// cogdrive/model/batch.h — scenes of variable size as padded tensors with masks.
//
// Padded layout: agents [0, A) with A = the largest agent count of the batch, then lanes
// [A, A + L); token N = A + L. Padded tokens have zero features, mask false, and a single
// valid edge (to themselves) so that no attention row is empty. Frames as in
// features/scene_features.h; `agent_pose` is each agent's pose in the centre agent's frame.
#pragma once

#include <torch/torch.h>

#include <vector>

#include "cogdrive/features/scene_features.h"

namespace cogdrive::model {

struct Batch {
  int64_t num_scenes = 0;
  torch::Tensor agent_history;  // [B, A, Th, C_a] float
  torch::Tensor agent_type;     // [B, A] int64 (ObjectType)
  torch::Tensor agent_mask;     // [B, A] bool
  torch::Tensor agent_pose;     // [B, A, 3] x, y (m), heading (rad) in the centre agent's frame
  torch::Tensor lane_features;  // [B, L, P, C_l] float
  torch::Tensor lane_type;      // [B, L] int64 (LaneType)
  torch::Tensor lane_mask;      // [B, L] bool
  torch::Tensor edge_index;     // [B, N, E] int64 token index in the padded layout
  torch::Tensor edge_mask;      // [B, N, E] bool
  torch::Tensor edge_rel;       // [B, N, E, 5] relative pose (features::RelativePose)
  // Targets.
  torch::Tensor future;         // [B, A, Tf, 3] x, y (m), heading (rad), agent frame
  torch::Tensor future_valid;   // [B, A, Tf] bool
  torch::Tensor neighbor_index; // [B, M] int64 agent index (0 where padded)
  torch::Tensor neighbor_mode;  // [B, M] int64 in {-1, 0, 1}
  torch::Tensor neighbor_side;  // [B, M] float, +1 left / -1 right / 0 undefined
  torch::Tensor neighbor_mask;  // [B, M] bool

  Batch To(const torch::Device& device) const;
};

// Pads and stacks the scenes (all with the same history/future/lane_points/edges_per_token,
// checked) on the CPU; call To() to move. Empty input is a programmer error.
Batch Collate(const std::vector<const features::SceneFeatures*>& scenes);

}  // namespace cogdrive::model
