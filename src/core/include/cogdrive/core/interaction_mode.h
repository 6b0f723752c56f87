// cogdrive/core/interaction_mode.h — interaction-mode labels of (focal, neighbour) pairs from
// the cumulative change of relative bearing over the future, as in the paper. Shared by scene
// generation (labels stored with generated scenes) and prediction (mode-conditioned heads).
//
// Definition (map frame, radians, CCW positive):
//   beta_t  = atan2(y_j - y_i, x_j - x_i)  — WORLD bearing of neighbour j seen from focal i at
//             step t. The world bearing (not the bearing relative to i's heading) is used so
//             that the sum below measures only the relative motion, not i's own turning.
//   dtheta  = sum_t wrap(beta_{t+1} - beta_t) over consecutive steps t = t0 .. T-1 where both
//             agents are valid, t0 = the last observed step (so the step from the last observed
//             step into the future counts). A gap is bridged from the last valid bearing.
//   side    = sign(Cross(h_i, p_j - p_i)) at the first step of the sum: +1 when j starts on
//             i's LEFT, -1 on its RIGHT (h_i: i's unit heading at that step).
//   mode    = 0 (neutral) when |dtheta| <= threshold_rad, else sign(side * dtheta):
//             +1 aggressive, -1 yield (derivation below).
//
// Sign convention, worked through: i drives +x, j crosses from i's right (side -1). If i goes
// first, j ends up behind i: j's bearing rotates from front-right (-45 deg) to rear-right
// (about -165 deg), dtheta < 0, so side * dtheta > 0. If j goes first it passes in front:
// the bearing rotates from -45 deg to +75 deg, dtheta > 0, side * dtheta < 0. Mirrored for
// a neighbour from the left. Hence
//   mode = +1 (aggressive: i passes first, j falls behind) when side * dtheta > +threshold,
//   mode = -1 (yield: j passes first, i falls behind)      when side * dtheta < -threshold.
// This holds for crossings and for merges from either side. `cumulative_bearing_change_rad`
// stores side * dtheta (so its sign is the mode's sign); a pair without a defined side
// (j exactly ahead or behind throughout) is neutral with 0.
//
// Example:
//   InteractionModeOptions opt;            // 2 nearest neighbours, 0.35 rad
//   scene.interaction_labels = ComputeInteractionLabels(scene, opt);
#pragma once

#include <limits>
#include <string>
#include <vector>

#include "cogdrive/core/scenario.h"

namespace cogdrive {

struct InteractionModeOptions {
  // |side * dtheta| above this (rad) is yield/aggressive, at or below is neutral. 0.35 rad
  // (20 deg) separates crossings decided by one agent from the bearing noise of agents that
  // simply drive side by side or follow.
  double threshold_rad = 0.35;
  // Neighbours: the n agents nearest the focal at the last observed step (both valid there).
  int num_neighbors = 3;
  // Neighbours farther than this (m) at the last observed step are not labelled.
  double max_neighbor_distance_m = std::numeric_limits<double>::infinity();

  // False (and *why names the field) when an option is out of range.
  bool IsValid(std::string* why) const;
};

// The mode of one pair (focal_id, neighbor_id); neutral (mode 0) when either is absent or
// they share fewer than two valid steps from the last observed step on.
InteractionLabel ComputeInteractionLabel(const Scenario& scenario, const std::string& focal_id,
                                         const std::string& neighbor_id,
                                         const InteractionModeOptions& options);

// Labels of the focal agent with each of its num_neighbors nearest neighbours, nearest first.
// Empty when the scene has no focal agent or the focal is not valid at the last observed step.
// Throws ConfigError on invalid options.
std::vector<InteractionLabel> ComputeInteractionLabels(const Scenario& scenario,
                                                       const InteractionModeOptions& options);

// "yield", "neutral", "aggressive" for -1, 0, +1.
const char* InteractionModeName(int mode);

}  // namespace cogdrive
