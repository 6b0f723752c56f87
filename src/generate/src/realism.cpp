#include "cogdrive/generate/realism.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "cogdrive/core/box.h"
#include "cogdrive/generate/layouts.h"
#include "cogdrive/map/drivable_surface.h"
#include "cogdrive/map/map.h"
#include "cogdrive/map/polyline.h"

namespace cogdrive::generate {

namespace {

bool Fail(std::string* why, const char* msg) {
  if (why) *why = msg;
  return false;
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

// Moves a road user's track across its heading by a slowly varying offset (lateral offsets).
void AddLateralOffset(const RealismOptions& o, Rng& rng, Track* t) {
  const double rho = o.lateral_correlation, innovation = o.lateral_offset_m * std::sqrt(1.0 - rho * rho);
  double e = rng.Normal(0.0, o.lateral_offset_m);
  for (AgentState& s : t->states) {
    if (!s.valid) continue;
    s.x -= std::sin(s.heading) * e;
    s.y += std::cos(s.heading) * e;
    e = rho * e + rng.Normal(0.0, innovation);
  }
}

bool DrivesInLanes(ObjectType type) {
  return type == ObjectType::kVehicle || type == ObjectType::kBus || type == ObjectType::kMotorcyclist ||
         type == ObjectType::kCyclist;
}

// Drops the history steps [from, to) of a track (clamped below its last observed step).
void Hide(Track* t, int from, int to) {
  for (int k = std::max(from, 0); k < to && k < static_cast<int>(t->states.size()); ++k) t->states[k].valid = false;
}

// Where parked cars may go: the rightmost lanes outside junctions with a kerb long enough,
// and the drivable surface they must stay off (lanes and junction areas; crossings lie on it).
struct Kerbs {
  std::vector<const LaneSegment*> lanes;
  DrivableSurface surface;
  explicit Kerbs(const Map& map) : surface(&map) {
    for (const LaneSegment& l : map.lane_segments)
      if (l.lane_type == LaneType::kVehicle && !l.is_intersection && !l.right_neighbor &&
          l.right_boundary.size() >= 2 && Length(l.right_boundary) > 12.0)
        lanes.push_back(&l);
  }
};

// A parked car beside a random kerb lane, or nothing when the draw does not fit.
bool TryPark(const Scenario& s, const Kerbs& kerbs, Rng& rng, int index, Track* out) {
  if (kerbs.lanes.empty()) return false;
  const LaneSegment& lane = *kerbs.lanes[static_cast<size_t>(rng.UniformInt(0, static_cast<int>(kerbs.lanes.size()) - 1))];
  const double along = rng.Uniform(4.0, Length(lane.right_boundary) - 4.0);
  const Vec2 p = Interpolate(lane.right_boundary, along);
  const double heading = HeadingAt(lane.right_boundary, along);
  const double length = rng.Uniform(4.0, 5.0), width = rng.Uniform(1.7, 2.0);
  const Vec2 outward{std::sin(heading), -std::cos(heading)};  // right of the travel direction
  const double off = width / 2 + rng.Uniform(0.2, 0.5);
  const OrientedBox box{{p.x + outward.x * off, p.y + outward.y * off}, heading, length, width};
  // Off the drivable surface: every corner and the centre.
  if (kerbs.surface.Contains(box.center, 0.0)) return false;
  for (const Vec2& c : box.Corners())
    if (kerbs.surface.Contains(c, 0.0)) return false;
  // Clear of every track at every step.
  const OrientedBox grown{box.center, heading, length + 0.6, width + 0.6};
  for (const Track& t : s.tracks) {
    const BoxSize size = AgentBoxSize(t);
    for (const AgentState& st : t.states)
      if (st.valid && BoxesOverlap(grown, OrientedBox{{st.x, st.y}, st.heading, size.length_m, size.width_m}))
        return false;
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
  if (!(lateral_offset_m >= 0) || !std::isfinite(lateral_offset_m)) return Fail(why, "realism.lateral_offset_m: expected >= 0");
  if (!(lateral_correlation >= 0 && lateral_correlation < 1))
    return Fail(why, "realism.lateral_correlation: expected in [0, 1)");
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
  // Offsets first: the parked cars keep clear of where the tracks then are.
  if (o.lateral_offset_m > 0)
    for (Track& t : s->tracks)
      if (DrivesInLanes(t.type)) AddLateralOffset(o, rng, &t);
  if (s->map && o.parked_vehicles > 0) {
    const Kerbs kerbs(*s->map);
    for (int k = 0, placed = 0; k < 4 * o.parked_vehicles && placed < o.parked_vehicles; ++k) {
      Track parked;
      if (TryPark(*s, kerbs, rng, placed, &parked)) s->tracks.push_back(std::move(parked)), ++placed;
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
