// cogdrive/features/scene_features.h — the model's input and targets extracted from a
// Scenario, in plain C++ (no LibTorch): the model module turns these arrays into tensors.
//
// Tokens: the agents present at the current step (token 0 .. A-1, the centre first: the
// focal, or the planning ego), then the lane segments around the centre (token A .. A+L-1). Every token has its own frame:
//   agent:  origin = the agent's position at the current step, +x = its heading there;
//   lane:   origin = the centroid of the segment's resampled points, +x = the segment's
//           direction (first to last point).
// All positions inside a token's features are in that token's frame (metres), so the
// features are invariant to where the scene is in the map; the tokens are tied together only
// through the pairwise relative poses r_ij (RelativePose) on the k-nearest-token edges.
//
// Example:
//   cogdrive::features::FeatureOptions opt;           // 50 history steps, 60 future steps
//   auto f = cogdrive::features::ExtractSceneFeatures(scene, scene.num_observed - 1, opt);
//   float x = f.agent_history[f.AgentStepOffset(a, t) + features::kHistX];
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "cogdrive/core/geometry.h"
#include "cogdrive/core/interaction_mode.h"
#include "cogdrive/core/scenario.h"
#include "cogdrive/map/map.h"

namespace cogdrive::features {

// Channels of one history step of one agent, in the agent's frame at the current step.
enum AgentHistoryChannel {
  kHistX = 0,    // position, m
  kHistY,
  kHistDx,       // displacement from the previous step, m (0 when either step is invalid)
  kHistDy,
  kHistCos,      // cos / sin of the heading relative to the current heading
  kHistSin,
  kHistVx,       // velocity, m/s
  kHistVy,
  kHistValid,    // 1 valid, 0 missing (then every other channel is 0)
  kNumAgentHistoryChannels
};

// Channels of one resampled point of one lane segment, in the segment's frame.
enum LanePointChannel {
  kLaneX = 0,        // position, m
  kLaneY,
  kLaneTx,           // unit tangent (direction of travel)
  kLaneTy,
  kLaneIntersection, // 1 when the lane is inside an intersection
  kNumLanePointChannels
};

// Pairwise relative pose of token j seen from token i: [sin dtheta, cos dtheta, sin beta,
// cos beta, d] with dtheta = wrap(theta_j - theta_i), beta = bearing of j's origin in i's
// frame, d = distance in metres. beta = 0 when the origins coincide.
inline constexpr int kNumRelChannels = 5;
std::array<float, kNumRelChannels> RelativePose(const Pose2& i, const Pose2& j);

struct FeatureOptions {
  // Steps of history including the current one (AV2: 50 = 5 s at 10 Hz). Scenes with a
  // shorter history are padded with invalid steps at the start.
  int history_steps = 50;
  // Future steps the model predicts and the targets cover (AV2: 60 = 6 s).
  int future_steps = 60;
  // Agents farther than this from the focal at the current step are left out (m); 100 m
  // covers everything that can interact within 6 s at urban speeds.
  double agent_radius_m = 100.0;
  // At most this many agents (nearest the focal first); bounds training cost.
  int max_agents = 64;
  // Lane segments whose centroid lies within this radius of the focal (m).
  double lane_radius_m = 80.0;
  // At most this many lane segments (nearest first).
  int max_lanes = 160;
  // Lane centrelines are cut into pieces of at most this length (m) ...
  double lane_segment_length_m = 15.0;
  // ... each resampled to this many evenly spaced points.
  int lane_points = 10;
  // Each token attends to itself and its k nearest tokens (agents and lanes alike).
  int num_neighbors = 16;
  // Of an agent's k edges, up to this many go to lane segments on the lane routes ahead of
  // it instead of the nearest tokens: the pieces of the lanes reachable along successors
  // from the lanes it is on (within 4 m, heading within 90 degrees), at most
  // route_reach_s * speed + route_reach_min_m ahead, nearest along the route first. Without
  // them an agent sees lanes only within ~20 m, less than a 6 s future needs. 0 = off (k
  // nearest tokens only, the first design).
  int route_lane_neighbors = 0;
  double route_reach_s = 6.0;
  double route_reach_min_m = 30.0;
  // Interaction-mode labels of the focal with its nearest neighbours (targets of Lmode).
  InteractionModeOptions interaction;

  // False (and *why names the field and the rule) when an option is out of range.
  bool IsValid(std::string* why) const;
};

// Everything the model needs about one scene at one current step.
struct SceneFeatures {
  std::string scenario_id;
  int current_step = 0;
  int history_steps = 0, future_steps = 0, lane_points = 0;
  int num_agents = 0, num_lanes = 0;
  int edges_per_token = 0;  // 1 (self) + num_neighbors

  // Agents (the focal is agent 0).
  std::vector<std::string> agent_ids;
  std::vector<ObjectType> agent_types;
  std::vector<Pose2> agent_poses;        // map frame, current step
  std::vector<float> agent_history;      // [A][history_steps][kNumAgentHistoryChannels]

  // Lane segments.
  std::vector<int64_t> lane_ids;         // source lane of each segment
  std::vector<LaneType> lane_types;
  std::vector<Pose2> lane_poses;         // map frame
  std::vector<float> lane_features;      // [L][lane_points][kNumLanePointChannels]

  // k-nearest-token edges, tokens numbered agents first then lanes. Edge 0 of every token is
  // the token itself; missing edges (fewer than k other tokens) have index -1 and zero rel.
  std::vector<int> edge_index;           // [A+L][edges_per_token]
  std::vector<float> edge_rel;           // [A+L][edges_per_token][kNumRelChannels]

  // Targets; future_valid all 0 when the scene has no future beyond the current step.
  std::vector<float> future;             // [A][future_steps][3]: x, y, heading (agent frame)
  std::vector<uint8_t> future_valid;     // [A][future_steps]
  // Interaction-mode labels of the focal (agent 0) with its labelled neighbours.
  std::vector<int> neighbor_index;       // agent index of each labelled neighbour
  std::vector<int> neighbor_mode;        // -1 yield, 0 neutral, +1 aggressive
  std::vector<float> neighbor_side;      // +1: starts on the focal's left, -1 right, 0 none

  int num_tokens() const { return num_agents + num_lanes; }
  size_t AgentStepOffset(int agent, int step) const {
    return (static_cast<size_t>(agent) * history_steps + step) * kNumAgentHistoryChannels;
  }
  size_t LanePointOffset(int lane, int point) const {
    return (static_cast<size_t>(lane) * lane_points + point) * kNumLanePointChannels;
  }
  size_t EdgeOffset(int token, int edge) const {
    return static_cast<size_t>(token) * edges_per_token + edge;
  }
  size_t FutureOffset(int agent, int step) const {
    return static_cast<size_t>(agent) * future_steps + step;
  }
};

// Which agent the scene is centred on: the focal track when valid at current_step, else the
// ego, else the first track valid there. Empty string when no track is valid there.
std::string CenterTrackId(const Scenario& scenario, int current_step);

// Extracts the features at `current_step` (only states at steps <= current_step enter the
// inputs; later steps only enter the targets). `center` names the agent the scene is centred
// on (token 0: the conditioning ego of the modality queries, the crop centre); empty =
// CenterTrackId. A `center` that is unknown or not valid at current_step is an Error.
// `required_ids` are always included as agents (after the centre), whatever their distance
// and max_agents; unknown or invalid ids are ignored. Labels come from ComputeInteractionLabels (they need current_step ==
// num_observed - 1; otherwise there are none).
// Throws ConfigError on invalid options and cogdrive::Error naming the scene when no track
// is valid at current_step or current_step is out of range.
SceneFeatures ExtractSceneFeatures(const Scenario& scenario, int current_step,
                                   const FeatureOptions& options,
                                   const std::vector<std::string>& required_ids = {},
                                   const std::string& center = {});

}  // namespace cogdrive::features
