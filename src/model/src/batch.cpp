#include "cogdrive/model/batch.h"

#include <algorithm>

#include "cogdrive/core/error.h"

namespace cogdrive::model {

namespace f = cogdrive::features;

Batch Batch::To(const torch::Device& device) const {
  Batch b = *this;
  for (torch::Tensor* t : {&b.agent_history, &b.agent_type, &b.agent_mask, &b.agent_pose,
                           &b.lane_features, &b.lane_type, &b.lane_mask, &b.edge_index,
                           &b.edge_mask, &b.edge_rel, &b.future, &b.future_valid,
                           &b.neighbor_index, &b.neighbor_mode, &b.neighbor_side,
                           &b.neighbor_mask})
    if (t->defined()) *t = t->to(device, /*non_blocking=*/true);
  return b;
}

Batch Collate(const std::vector<const f::SceneFeatures*>& scenes) {
  COGDRIVE_CHECK(!scenes.empty(), "Collate needs at least one scene");
  const f::SceneFeatures& s0 = *scenes[0];
  const int64_t B = scenes.size(), Th = s0.history_steps, Tf = s0.future_steps,
                P = s0.lane_points, E = s0.edges_per_token;
  int64_t A = 1, L = 0, M = 0;
  for (const auto* s : scenes) {
    COGDRIVE_CHECK(s->history_steps == Th && s->future_steps == Tf && s->lane_points == P &&
                       s->edges_per_token == E,
                   "Collate: scenes extracted with different feature options");
    A = std::max<int64_t>(A, s->num_agents);
    L = std::max<int64_t>(L, s->num_lanes);
    M = std::max<int64_t>(M, s->neighbor_index.size());
  }
  const int64_t N = A + L;
  const int64_t Ca = f::kNumAgentHistoryChannels, Cl = f::kNumLanePointChannels,
                Cr = f::kNumRelChannels;
  auto fopt = torch::TensorOptions().dtype(torch::kFloat32);
  auto lopt = torch::TensorOptions().dtype(torch::kInt64);
  auto bopt = torch::TensorOptions().dtype(torch::kBool);
  Batch b;
  b.num_scenes = B;
  b.agent_history = torch::zeros({B, A, Th, Ca}, fopt);
  b.agent_type = torch::zeros({B, A}, lopt);
  b.agent_mask = torch::zeros({B, A}, bopt);
  b.agent_pose = torch::zeros({B, A, 3}, fopt);
  b.lane_features = torch::zeros({B, L, P, Cl}, fopt);
  b.lane_type = torch::zeros({B, L}, lopt);
  b.lane_mask = torch::zeros({B, L}, bopt);
  b.edge_index = torch::zeros({B, N, E}, lopt);
  b.edge_mask = torch::zeros({B, N, E}, bopt);
  b.edge_rel = torch::zeros({B, N, E, Cr}, fopt);
  b.future = torch::zeros({B, A, Tf, 3}, fopt);
  b.future_valid = torch::zeros({B, A, Tf}, bopt);
  b.neighbor_index = torch::zeros({B, M}, lopt);
  b.neighbor_mode = torch::zeros({B, M}, lopt);
  b.neighbor_side = torch::zeros({B, M}, fopt);
  b.neighbor_mask = torch::zeros({B, M}, bopt);

  float* hist = b.agent_history.data_ptr<float>();
  int64_t* atype = b.agent_type.data_ptr<int64_t>();
  bool* amask = b.agent_mask.data_ptr<bool>();
  float* apose = b.agent_pose.data_ptr<float>();
  float* lane = b.lane_features.data_ptr<float>();
  int64_t* ltype = b.lane_type.data_ptr<int64_t>();
  bool* lmask = b.lane_mask.data_ptr<bool>();
  int64_t* eidx = b.edge_index.data_ptr<int64_t>();
  bool* emask = b.edge_mask.data_ptr<bool>();
  float* erel = b.edge_rel.data_ptr<float>();
  float* fut = b.future.data_ptr<float>();
  bool* fvalid = b.future_valid.data_ptr<bool>();
  int64_t* nidx = b.neighbor_index.data_ptr<int64_t>();
  int64_t* nmode = b.neighbor_mode.data_ptr<int64_t>();
  float* nside = b.neighbor_side.data_ptr<float>();
  bool* nmask = b.neighbor_mask.data_ptr<bool>();

  for (int64_t i = 0; i < B; ++i) {
    const f::SceneFeatures& s = *scenes[i];
    const int64_t Ai = s.num_agents, Li = s.num_lanes;
    std::copy(s.agent_history.begin(), s.agent_history.end(), hist + i * A * Th * Ca);
    std::copy(s.future.begin(), s.future.end(), fut + i * A * Tf * 3);
    std::copy(s.future_valid.begin(), s.future_valid.end(), fvalid + i * A * Tf);
    std::copy(s.lane_features.begin(), s.lane_features.end(), lane + i * L * P * Cl);
    const Pose2 center = s.agent_poses[0];
    for (int64_t a = 0; a < Ai; ++a) {
      atype[i * A + a] = static_cast<int64_t>(s.agent_types[a]);
      amask[i * A + a] = true;
      const Vec2 p = center.ToLocal(s.agent_poses[a].position);
      apose[(i * A + a) * 3 + 0] = static_cast<float>(p.x);
      apose[(i * A + a) * 3 + 1] = static_cast<float>(p.y);
      apose[(i * A + a) * 3 + 2] = static_cast<float>(WrapAngle(s.agent_poses[a].heading - center.heading));
    }
    for (int64_t l = 0; l < Li; ++l) {
      ltype[i * L + l] = static_cast<int64_t>(s.lane_types[l]);
      lmask[i * L + l] = true;
    }
    // Scene token t -> padded token.
    auto remap = [&](int t) -> int64_t { return t < Ai ? t : A + (t - Ai); };
    for (int64_t n = 0; n < N; ++n) {
      const bool real = n < A ? n < Ai : (n - A) < Li;
      const int64_t base = (i * N + n) * E;
      for (int64_t e = 0; e < E; ++e) eidx[base + e] = n;  // padded edges point at the token itself
      if (!real) {
        emask[base] = true;
        continue;
      }
      const int t = n < A ? static_cast<int>(n) : static_cast<int>(Ai + (n - A));
      for (int64_t e = 0; e < E; ++e) {
        const int j = s.edge_index[s.EdgeOffset(t, e)];
        if (j < 0) continue;
        eidx[base + e] = remap(j);
        emask[base + e] = true;
        std::copy_n(&s.edge_rel[s.EdgeOffset(t, e) * Cr], Cr, erel + (base + e) * Cr);
      }
    }
    for (size_t m = 0; m < s.neighbor_index.size(); ++m) {
      nidx[i * M + m] = s.neighbor_index[m];
      nmode[i * M + m] = s.neighbor_mode[m];
      nside[i * M + m] = s.neighbor_side[m];
      nmask[i * M + m] = s.neighbor_side[m] != 0.0f;  // no side: the surrogate is undefined
    }
  }
  return b;
}

}  // namespace cogdrive::model
