#include "commands.h"

#include <iomanip>
#include <map>
#include <ostream>

#include <nlohmann/json.hpp>

#include "cogdrive/core/error.h"
#include "cogdrive/map/map.h"
#include "cogdrive/viz/scene_render.h"

namespace cogdrive::app {

namespace {

nlohmann::ordered_json SceneJson(const Scenario& s) {
  nlohmann::ordered_json j;
  j["scenario_id"] = s.id;
  j["source"] = s.source;
  j["city"] = s.city;
  j["focal_track_id"] = s.focal_track_id;
  j["ego_track_id"] = s.ego_track_id;
  j["num_tracks"] = s.tracks.size();
  j["num_timesteps"] = s.num_timesteps;
  j["num_observed"] = s.num_observed;
  j["dt_s"] = s.dt_s;
  j["num_lane_segments"] = s.map ? s.map->lane_segments.size() : 0;
  j["num_crossings"] = s.map ? s.map->crossings.size() : 0;
  j["num_drivable_areas"] = s.map ? s.map->drivable_areas.size() : 0;
  std::map<std::string, int> types, categories;
  for (const auto& t : s.tracks) {
    ++types[ToString(t.type)];
    ++categories[ToString(t.category)];
  }
  j["object_types"] = types;
  j["categories"] = categories;
  j["path"] = s.source_path;
  return j;
}

void ReportProblems(const io::LoadSummary& summary, std::ostream& err) {
  for (const auto& w : summary.warnings) err << "warning: " << w << "\n";
  for (const auto& p : summary.problems) err << "skipped: " << p.message << "\n";
  if (summary.num_skipped > 0)
    err << summary.num_skipped << " of " << summary.num_sources << " sources skipped\n";
}

}  // namespace

int Inspect(const InspectOptions& options, std::ostream& out, std::ostream& err) {
  bool header = false;
  const auto summary = io::ForEachScene(options.path, options.load, [&](const Scenario& s) {
    if (options.json) {
      out << SceneJson(s).dump() << "\n";
      return true;
    }
    if (!header) {
      out << std::left << std::setw(38) << "scenario_id" << std::setw(14) << "city"
          << std::setw(10) << "focal" << std::right << std::setw(7) << "tracks" << std::setw(7)
          << "steps" << std::setw(6) << "obs" << std::setw(7) << "lanes" << std::setw(6)
          << "cross" << std::setw(7) << "areas" << "\n";
      header = true;
    }
    out << std::left << std::setw(38) << s.id << std::setw(14) << s.city << std::setw(10)
        << s.focal_track_id << std::right << std::setw(7) << s.tracks.size() << std::setw(7)
        << s.num_timesteps << std::setw(6) << s.num_observed << std::setw(7)
        << (s.map ? s.map->lane_segments.size() : 0) << std::setw(6)
        << (s.map ? s.map->crossings.size() : 0) << std::setw(7)
        << (s.map ? s.map->drivable_areas.size() : 0) << "\n";
    return true;
  });
  if (!options.json)
    out << summary.num_scenes << " scenes from " << summary.num_sources - summary.num_skipped
        << " sources\n";
  ReportProblems(summary, err);
  return summary.num_skipped > 0 ? kExitSkipped : kExitOk;
}

int Render(const RenderOptions& options, std::ostream& out, std::ostream& err) {
  std::optional<Scenario> chosen;
  int index = 0;
  const auto summary = io::ForEachScene(options.path, options.load, [&](const Scenario& s) {
    const bool match = options.scenario_id.empty() ? index == options.scene_index
                                                   : s.id == options.scenario_id;
    ++index;
    if (match) chosen = s;
    return !match;
  });
  ReportProblems(summary, err);
  if (!chosen) {
    err << options.path << ": no scene "
        << (options.scenario_id.empty() ? "#" + std::to_string(options.scene_index)
                                        : "'" + options.scenario_id + "'")
        << " (found " << index << ")\n";
    return kExitError;
  }
  viz::SceneRenderOptions render;
  render.step = options.step;
  render.draw_future = options.future;
  render.half_width_m = options.half_width_m;
  viz::RenderScenePng(*chosen, render, options.out_png);
  out << "wrote " << options.out_png << " (scenario " << chosen->id << ")\n";
  return summary.num_skipped > 0 ? kExitSkipped : kExitOk;
}

}  // namespace cogdrive::app
