#include "cogdrive/generate/realism.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "cogdrive/core/box.h"
#include "cogdrive/generate/layouts.h"
#include "cogdrive/map/map.h"
#include "cogdrive/map/polyline.h"

namespace cogdrive::generate {

namespace {

bool Fail(std::string* why, const char* msg) {
  if (why) *why = msg;
  return false;
}

bool InsidePolygon(const Polyline& poly, Vec2 p) {
  bool in = false;
  for (size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++) {
    const Vec2 a = poly[i], b = poly[j];
    if ((a.y > p.y) != (b.y > p.y) && p.x < (b.x - a.x) * (p.y - a.y) / (b.y - a.y) + a.x) in = !in;
  }
  return in;
}

void AddNoise(const RealismOptions& o, Rng& rng, Track* t) {
  const double rho = o.noise_correlation, innovation = o.position_noise_m * std::sqrt(1.0 - rho * rho);
  double nx = rng.Normal(0.0, o.position_noise_m), ny = rng.Normal(0.0, o.position_noise_m);
  for (AgentState& s : t->states) {
    if (!s.valid) continue;
    s.x += nx;
    s.y += ny;
    nx = rho * nx + rng.Normal(0.0, innovation);
    ny = rho * ny + rng.Normal(0.0, innovation);
  }
}

// Drops the history steps [from, to) of a track (clamped below its last observed step).
void Hide(Track* t, int from, int to) {
  for (int k = std::max(from, 0); k < to && k < static_cast<int>(t->states.size()); ++k) t->states[k].valid = false;
}

// A parked car beside a random rightmost lane, or nothing when the draw does not fit.
bool TryPark(const Scenario& s, Rng& rng, int index, Track* out) {
  const Map& map = *s.map;
  std::vector<const LaneSegment*> kerb;
  for (const LaneSegment& l : map.lane_segments)
    if (l.lane_type == LaneType::kVehicle && !l.is_intersection && !l.right_neighbor &&
        l.right_boundary.size() >= 2 && Length(l.right_boundary) > 12.0)
      kerb.push_back(&l);
  if (kerb.empty()) return false;
  const LaneSegment& lane = *kerb[static_cast<size_t>(rng.UniformInt(0, static_cast<int>(kerb.size()) - 1))];
  const double along = rng.Uniform(4.0, Length(lane.right_boundary) - 4.0);
  const Vec2 p = Interpolate(lane.right_boundary, along);
  const double heading = HeadingAt(lane.right_boundary, along);
  const double length = rng.Uniform(4.0, 5.0), width = rng.Uniform(1.7, 2.0);
  const Vec2 outward{std::sin(heading), -std::cos(heading)};  // right of the travel direction
  const double off = width / 2 + rng.Uniform(0.2, 0.5);
  const OrientedBox box{{p.x + outward.x * off, p.y + outward.y * off}, heading, length, width};
  // Outside every lane and crossing.
  const auto corners = box.Corners();
  std::vector<Vec2> probes(corners.begin(), corners.end());
  probes.push_back(box.center);
  for (const LaneSegment& l : map.lane_segments) {
    if (l.left_boundary.size() < 2 || l.right_boundary.size() < 2) continue;
    Polyline poly = l.left_boundary;
    for (auto it = l.right_boundary.rbegin(); it != l.right_boundary.rend(); ++it) poly.push_back(*it);
    for (Vec2 q : probes)
      if (InsidePolygon(poly, q)) return false;
  }
  for (const Crossing& c : map.crossings)
    for (Vec2 q : probes)
      if (InsidePolygon(c.Polygon(), q)) return false;
  // Clear of every track at every step.
  const OrientedBox grown{box.center, heading, length + 0.6, width + 0.6};
  for (const Track& t : s.tracks) {
    const double tl = t.length_m.value_or(4.5), tw = t.width_m.value_or(1.8);
    for (const AgentState& st : t.states)
      if (st.valid && BoxesOverlap(grown, OrientedBox{{st.x, st.y}, st.heading, tl, tw})) return false;
  }
  out->id = "parked" + std::to_string(index);
  out->type = ObjectType::kVehicle;
  out->category = TrackCategory::kUnscored;
  out->length_m = length;
  out->width_m = width;
  out->states.assign(static_cast<size_t>(s.num_timesteps), AgentState{true, box.center.x, box.center.y, heading, 0.0, 0.0});
  return true;
}

}  // namespace

bool RealismOptions::IsValid(std::string* why) const {
  if (!(position_noise_m >= 0) || !std::isfinite(position_noise_m)) return Fail(why, "realism.position_noise_m: expected >= 0");
  if (!(noise_correlation >= 0 && noise_correlation < 1)) return Fail(why, "realism.noise_correlation: expected in [0, 1)");
  if (!(late_start_share >= 0 && late_start_share <= 1)) return Fail(why, "realism.late_start_share: expected in [0, 1]");
  if (!(gap_share >= 0 && gap_share <= 1)) return Fail(why, "realism.gap_share: expected in [0, 1]");
  if (parked_vehicles < 0) return Fail(why, "realism.parked_vehicles: expected >= 0");
  return true;
}

RealismOptions RealismOptions::Av2() {
  RealismOptions o;
  o.position_noise_m = 0.10;
  o.noise_correlation = 0.9;
  o.late_start_share = 0.3;
  o.gap_share = 0.1;
  o.parked_vehicles = 6;
  return o;
}

void ApplyRealism(const RealismOptions& o, uint64_t seed, Scenario* s) {
  if (!o.Any()) return;
  Rng rng(seed);
  const int observed = s->num_observed;
  if (s->map && o.parked_vehicles > 0) {
    for (int k = 0, placed = 0; k < 4 * o.parked_vehicles && placed < o.parked_vehicles; ++k) {
      Track parked;
      if (TryPark(*s, rng, placed, &parked)) s->tracks.push_back(std::move(parked)), ++placed;
    }
  }
  for (Track& t : s->tracks) {
    const bool focal = t.id == s->focal_track_id;
    if (!focal && observed >= 4 && !t.states.empty() && t.states[0].valid && rng.Bernoulli(o.late_start_share))
      Hide(&t, 0, rng.UniformInt(1, observed - 2));
    if (!focal && observed >= 8 && rng.Bernoulli(o.gap_share)) {
      const int from = rng.UniformInt(1, observed - 5);
      Hide(&t, from, std::min(from + rng.UniformInt(3, 15), observed - 1));
    }
    if (o.position_noise_m > 0) AddNoise(o, rng, &t);
  }
}

}  // namespace cogdrive::generate
