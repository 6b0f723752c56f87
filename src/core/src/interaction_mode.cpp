#include "cogdrive/core/interaction_mode.h"

#include <algorithm>
#include <cmath>

#include "cogdrive/core/error.h"

namespace cogdrive {

bool InteractionModeOptions::IsValid(std::string* why) const {
  auto fail = [&](const char* msg) {
    if (why) *why = msg;
    return false;
  };
  if (!(threshold_rad >= 0.0) || !std::isfinite(threshold_rad))
    return fail("threshold_rad: expected a finite value >= 0");
  if (num_neighbors < 0) return fail("num_neighbors: expected >= 0");
  if (!(max_neighbor_distance_m > 0.0)) return fail("max_neighbor_distance_m: expected > 0");
  return true;
}

const char* InteractionModeName(int mode) {
  return mode < 0 ? "yield" : mode > 0 ? "aggressive" : "neutral";
}

namespace {

InteractionLabel LabelPair(const Scenario& s, const Track& focal, const Track& other,
                           const InteractionModeOptions& options) {
  InteractionLabel label;
  label.neighbor_id = other.id;
  const int t0 = std::max(0, s.num_observed - 1);
  const int end = std::min<int>({s.num_timesteps, static_cast<int>(focal.states.size()),
                                 static_cast<int>(other.states.size())});
  bool have_prev = false;
  double prev_bearing = 0.0, sum = 0.0;
  int side = 0;
  for (int t = t0; t < end; ++t) {
    const AgentState& a = focal.states[t];
    const AgentState& b = other.states[t];
    if (!a.valid || !b.valid) continue;
    const Vec2 rel = b.position() - a.position();
    const double dist = Norm(rel);
    if (side == 0 && dist > 1e-9) {
      const Vec2 h{std::cos(a.heading), std::sin(a.heading)};
      const double c = Cross(h, rel) / dist;  // sine of the angle from i's heading to j
      if (std::abs(c) > 1e-3) side = c > 0 ? 1 : -1;
    }
    if (dist <= 1e-9) continue;  // bearing undefined at coincidence
    const double bearing = std::atan2(rel.y, rel.x);
    if (have_prev) sum += WrapAngle(bearing - prev_bearing);
    prev_bearing = bearing;
    have_prev = true;
  }
  if (side == 0) return label;
  label.cumulative_bearing_change_rad = side * sum;
  if (label.cumulative_bearing_change_rad > options.threshold_rad) label.mode = 1;
  if (label.cumulative_bearing_change_rad < -options.threshold_rad) label.mode = -1;
  return label;
}

}  // namespace

InteractionLabel ComputeInteractionLabel(const Scenario& scenario, const std::string& focal_id,
                                         const std::string& neighbor_id,
                                         const InteractionModeOptions& options) {
  const Track* focal = scenario.FindTrack(focal_id);
  const Track* other = scenario.FindTrack(neighbor_id);
  if (!focal || !other) {
    InteractionLabel label;
    label.neighbor_id = neighbor_id;
    return label;
  }
  return LabelPair(scenario, *focal, *other, options);
}

std::vector<InteractionLabel> ComputeInteractionLabels(const Scenario& scenario,
                                                       const InteractionModeOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw ConfigError("InteractionModeOptions", why);
  std::vector<InteractionLabel> labels;
  const Track* focal = scenario.Focal();
  const int t = scenario.num_observed - 1;
  if (!focal || t < 0 || t >= static_cast<int>(focal->states.size()) || !focal->states[t].valid)
    return labels;
  const Vec2 p = focal->states[t].position();
  struct Candidate {
    double distance;
    const Track* track;
  };
  std::vector<Candidate> candidates;
  for (const Track& track : scenario.tracks) {
    if (&track == focal || t >= static_cast<int>(track.states.size()) || !track.states[t].valid)
      continue;
    const double d = Distance(track.states[t].position(), p);
    if (d <= options.max_neighbor_distance_m) candidates.push_back({d, &track});
  }
  // Ties broken by id so the labels do not depend on track order.
  std::sort(candidates.begin(), candidates.end(), [](const Candidate& a, const Candidate& b) {
    return a.distance != b.distance ? a.distance < b.distance : a.track->id < b.track->id;
  });
  if (static_cast<int>(candidates.size()) > options.num_neighbors)
    candidates.resize(options.num_neighbors);
  for (const Candidate& c : candidates) labels.push_back(LabelPair(scenario, *focal, *c.track, options));
  return labels;
}

}  // namespace cogdrive
