// cogdrive/core/scenario.h — the one scene model every reader produces and every later part
// (features, evaluation, planning, simulation) consumes.
//
// Frames and units: all positions are in the scenario's map frame (Argoverse 2: city frame;
// INTERACTION: the map's local metric frame; generated: the SUMO network frame), metres;
// headings in radians CCW from +x; velocities in m/s in the same frame; time steps are
// uniform at `dt_s` seconds.
//
// Example:
//   cogdrive::Scenario s = cogdrive::io::ReadScene("scenario_x.parquet");
//   const cogdrive::Track* focal = s.FindTrack(s.focal_track_id);
//   for (int t = 0; t < s.num_observed; ++t) if (focal->states[t].valid) ...
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cogdrive/core/geometry.h"

namespace cogdrive {

struct Map;  // cogdrive/map/map.h

// Argoverse 2's object types; other datasets map onto these.
enum class ObjectType {
  kVehicle,
  kPedestrian,
  kMotorcyclist,
  kCyclist,
  kBus,
  kStatic,
  kBackground,
  kConstruction,
  kRiderlessBicycle,
  kUnknown,
};

// Argoverse 2's categories (numeric values are the dataset's `object_category`).
enum class TrackCategory { kFragment = 0, kUnscored = 1, kScored = 2, kFocal = 3 };

// "vehicle", "pedestrian", ... exactly as Argoverse 2 spells them.
const char* ToString(ObjectType type);
const char* ToString(TrackCategory category);  // "fragment", "unscored", "scored", "focal"
// Parses Argoverse 2's spelling; std::nullopt for an unknown name.
std::optional<ObjectType> ParseObjectType(const std::string& name);
inline constexpr int kNumObjectTypes = 10;

// True for the types that move on lanes (vehicle, bus, motorcyclist).
bool IsVehicleLike(ObjectType type);
// True for the types that do not move by definition (static, background, construction):
// every predictor holds them where they are.
inline bool IsStationaryType(ObjectType type) {
  return type == ObjectType::kStatic || type == ObjectType::kBackground || type == ObjectType::kConstruction;
}

// One agent's state at one time step, map frame.
struct AgentState {
  bool valid = false;
  double x = 0.0, y = 0.0;    // m
  double heading = 0.0;       // rad
  double vx = 0.0, vy = 0.0;  // m/s
  Vec2 position() const { return {x, y}; }
};

struct Track;

// Length and width (m) of an agent's box: the track's own size when it has one, else a
// per-type default (vehicle 4.5 x 2.0, bus 12 x 2.6, cyclist / motorcyclist 2.0 x 0.7,
// pedestrian 0.7 x 0.7, static / background / unknown 1.0 x 1.0).
struct BoxSize {
  double length_m = 0.0;
  double width_m = 0.0;
};
BoxSize AgentBoxSize(const Track& track);

struct Track {
  std::string id;
  ObjectType type = ObjectType::kUnknown;
  TrackCategory category = TrackCategory::kUnscored;
  std::vector<AgentState> states;  // one per scenario time step (num_timesteps), valid or not
  // Bounding-box size where the dataset gives it (INTERACTION, generated); metres.
  std::optional<double> length_m, width_m;

  int NumValid() const;
  // Whether the track has a valid state at `step` (false outside its states).
  bool ValidAt(int step) const {
    return step >= 0 && step < static_cast<int>(states.size()) && states[step].valid;
  }
  // Index of the first / last valid step, -1 when none.
  int FirstValid() const;
  int LastValid() const;
};

// Interaction-mode label of one (focal, neighbour) pair, from the cumulative change of
// relative bearing over the future (see the paper): -1 yield, 0 neutral, +1 aggressive.
struct InteractionLabel {
  std::string neighbor_id;
  int mode = 0;
  double cumulative_bearing_change_rad = 0.0;
};

struct Scenario {
  std::string id;
  std::string source;      // "av2", "interaction", "generated", ...
  std::string city;        // AV2 city name; INTERACTION / generated: the location or layout
  std::string source_path; // file the scene came from (for messages)

  double dt_s = 0.1;                    // uniform step, seconds
  std::vector<int64_t> timestamps_ns;   // one per step
  int num_timesteps = 0;
  int num_observed = 0;                 // steps [0, num_observed) are observed history

  std::string focal_track_id;
  std::string ego_track_id;             // AV2: "AV"; empty when the data has no ego

  std::vector<Track> tracks;
  std::shared_ptr<const Map> map;       // shared: INTERACTION cases share one map

  // Generated scenes carry labels and tags; readers of real data leave them empty.
  std::vector<InteractionLabel> interaction_labels;
  std::map<std::string, std::string> tags;  // e.g. layout=roundabout, rare=late_yield

  const Track* FindTrack(const std::string& track_id) const;  // nullptr when absent
  const Track* Focal() const { return FindTrack(focal_track_id); }
  const Track* Ego() const { return FindTrack(ego_track_id); }
  // The rare behaviour a generated scene involves: tags["rare"] when it is neither empty nor
  // "none" (the generator's tag for ordinary scenes), else "" (also for real data).
  std::string RareBehaviour() const {
    const auto it = tags.find("rare");
    return it == tags.end() || it->second == "none" ? std::string() : it->second;
  }
};

// Throws cogdrive::Error naming the scene when an invariant of the model is broken:
// step counts, state vector lengths, finite values in valid states, unique track ids,
// focal/ego ids present. Every reader calls it before returning a scene.
void ValidateScenario(const Scenario& scenario);

}  // namespace cogdrive
