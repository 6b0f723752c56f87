#include "cogdrive/io/scene_summary.h"

#include <iomanip>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>

#include "cogdrive/map/map.h"

namespace cogdrive::io {

std::string SceneSummaryJson(const Scenario& s) {
  std::map<std::string, int> types, categories;
  for (const auto& t : s.tracks) {
    ++types[ToString(t.type)];
    ++categories[ToString(t.category)];
  }
  const Map* map = s.map.get();
  const nlohmann::ordered_json j = {
      {"scenario_id", s.id}, {"source", s.source}, {"city", s.city}, {"focal_track_id", s.focal_track_id},
      {"ego_track_id", s.ego_track_id}, {"num_tracks", s.tracks.size()}, {"num_timesteps", s.num_timesteps},
      {"num_observed", s.num_observed}, {"dt_s", s.dt_s},
      {"num_lane_segments", map ? map->lane_segments.size() : 0}, {"num_crossings", map ? map->crossings.size() : 0},
      {"num_drivable_areas", map ? map->drivable_areas.size() : 0}, {"object_types", types},
      {"categories", categories}, {"path", s.source_path}};
  return j.dump();
}

std::string SceneTableHeader() {
  std::ostringstream out;
  out << std::left << std::setw(46) << "scenario_id" << std::setw(24) << "city" << std::setw(10) << "focal"
      << std::right << std::setw(7) << "tracks" << std::setw(7) << "steps" << std::setw(6) << "obs" << std::setw(7)
      << "lanes" << std::setw(6) << "cross" << std::setw(7) << "areas" << "\n";
  return out.str();
}

std::string SceneTableRow(const Scenario& s) {
  std::ostringstream out;
  out << std::left << std::setw(46) << s.id << std::setw(24) << s.city << std::setw(10) << s.focal_track_id
      << std::right << std::setw(7) << s.tracks.size() << std::setw(7) << s.num_timesteps << std::setw(6)
      << s.num_observed << std::setw(7) << (s.map ? s.map->lane_segments.size() : 0) << std::setw(6)
      << (s.map ? s.map->crossings.size() : 0) << std::setw(7) << (s.map ? s.map->drivable_areas.size() : 0)
      << "\n";
  return out.str();
}

std::optional<Scenario> FindScene(const std::string& path, const LoadOptions& load, int scene_index,
                                  const std::string& scenario_id, LoadSummary* summary, std::string* why) {
  std::optional<Scenario> chosen;
  int index = 0;
  *summary = ForEachScene(path, load, [&](const Scenario& s) {
    const bool match = scenario_id.empty() ? index == scene_index : s.id == scenario_id;
    ++index;
    if (match) chosen = s;
    return !match;
  });
  if (!chosen && why)
    *why = path + ": no scene " +
           (scenario_id.empty() ? "#" + std::to_string(scene_index) : "'" + scenario_id + "'") + " (found " +
           std::to_string(index) + ")";
  return chosen;
}

}  // namespace cogdrive::io
