#include "cogdrive/core/scenario.h"

#include <cmath>
#include <unordered_set>

#include "cogdrive/core/error.h"

namespace cogdrive {

namespace {
constexpr const char* kTypeNames[kNumObjectTypes] = {
    "vehicle", "pedestrian", "motorcyclist", "cyclist",           "bus",
    "static",  "background", "construction", "riderless_bicycle", "unknown"};
}  // namespace

const char* ToString(ObjectType type) { return kTypeNames[static_cast<int>(type)]; }

const char* ToString(TrackCategory category) {
  switch (category) {
    case TrackCategory::kFragment: return "fragment";
    case TrackCategory::kUnscored: return "unscored";
    case TrackCategory::kScored: return "scored";
    case TrackCategory::kFocal: return "focal";
  }
  return "unknown";
}

std::optional<ObjectType> ParseObjectType(const std::string& name) {
  for (int i = 0; i < kNumObjectTypes; ++i)
    if (name == kTypeNames[i]) return static_cast<ObjectType>(i);
  return std::nullopt;
}

bool IsVehicleLike(ObjectType type) {
  return type == ObjectType::kVehicle || type == ObjectType::kBus ||
         type == ObjectType::kMotorcyclist;
}

BoxSize AgentBoxSize(const Track& track) {
  if (track.length_m && track.width_m && std::isfinite(*track.length_m) &&
      std::isfinite(*track.width_m) && *track.length_m > 0 && *track.width_m > 0)
    return {*track.length_m, *track.width_m};
  switch (track.type) {
    case ObjectType::kVehicle:
      return {4.5, 2.0};
    case ObjectType::kBus:
      return {12.0, 2.6};
    case ObjectType::kCyclist:
    case ObjectType::kMotorcyclist:
    case ObjectType::kRiderlessBicycle:
      return {2.0, 0.7};
    case ObjectType::kPedestrian:
      return {0.7, 0.7};
    case ObjectType::kStatic:
    case ObjectType::kBackground:
    case ObjectType::kConstruction:
    case ObjectType::kUnknown:
      return {1.0, 1.0};
  }
  return {1.0, 1.0};
}

int Track::NumValid() const {
  int n = 0;
  for (const auto& s : states) n += s.valid ? 1 : 0;
  return n;
}

int Track::FirstValid() const {
  for (int t = 0; t < static_cast<int>(states.size()); ++t)
    if (states[t].valid) return t;
  return -1;
}

int Track::LastValid() const {
  for (int t = static_cast<int>(states.size()) - 1; t >= 0; --t)
    if (states[t].valid) return t;
  return -1;
}

const Track* Scenario::FindTrack(const std::string& track_id) const {
  if (track_id.empty()) return nullptr;
  for (const auto& track : tracks)
    if (track.id == track_id) return &track;
  return nullptr;
}

void ValidateScenario(const Scenario& s) {
  const std::string where = s.source_path.empty() ? s.id : s.source_path;
  auto fail = [&](const std::string& field, const std::string& detail) {
    throw InputError(where, field, detail);
  };
  if (s.num_timesteps <= 0) fail("num_timesteps", "expected > 0");
  if (s.num_observed <= 0 || s.num_observed > s.num_timesteps)
    fail("num_observed", "expected 1.." + std::to_string(s.num_timesteps) + ", got " +
                             std::to_string(s.num_observed));
  if (!(s.dt_s > 0.0) || !std::isfinite(s.dt_s)) fail("dt_s", "expected a positive step");
  if (!s.timestamps_ns.empty() && static_cast<int>(s.timestamps_ns.size()) != s.num_timesteps)
    fail("timestamps", "expected one per time step");
  std::unordered_set<std::string> ids;
  for (const auto& track : s.tracks) {
    if (!ids.insert(track.id).second) fail("track_id", "duplicate track '" + track.id + "'");
    if (static_cast<int>(track.states.size()) != s.num_timesteps)
      fail("track " + track.id, "expected " + std::to_string(s.num_timesteps) + " states");
    for (size_t t = 0; t < track.states.size(); ++t) {
      const auto& st = track.states[t];
      if (st.valid && !(std::isfinite(st.x) && std::isfinite(st.y) && std::isfinite(st.heading) &&
                        std::isfinite(st.vx) && std::isfinite(st.vy)))
        fail("track " + track.id, "non-finite state at step " + std::to_string(t));
    }
    if ((track.length_m && !(*track.length_m > 0 && std::isfinite(*track.length_m))) ||
        (track.width_m && !(*track.width_m > 0 && std::isfinite(*track.width_m))))
      fail("track " + track.id, "size must be positive and finite");
  }
  if (!s.focal_track_id.empty() && !s.FindTrack(s.focal_track_id))
    fail("focal_track_id", "track '" + s.focal_track_id + "' is not in the scenario");
  if (!s.ego_track_id.empty() && !s.FindTrack(s.ego_track_id))
    fail("ego_track_id", "track '" + s.ego_track_id + "' is not in the scenario");
}

}  // namespace cogdrive
