// cogdrive/io/scene_summary.h — what `cogdrive inspect` prints about a scene (as a table row
// or one JSON object), and picking one scene of a source by id or index (`render`,
// `predict`).
//
// Example:
//   std::cout << io::SceneTableHeader();
//   io::ForEachScene("data/av2", {}, [](const Scenario& s) { std::cout << io::SceneTableRow(s); return true; });
//   std::cout << io::SceneSummaryJson(scene) << "\n";   // {"scenario_id": ..., "num_tracks": ...}
#pragma once

#include <optional>
#include <string>

#include "cogdrive/core/scenario.h"
#include "cogdrive/io/dataset.h"

namespace cogdrive::io {

// The scene as one line of JSON (no newline): id, source, city, focal and ego track ids,
// counts of tracks, time steps (all / observed), dt_s (seconds), lane segments, crossings,
// drivable areas, tracks per object type and per category, and the source path.
std::string SceneSummaryJson(const Scenario& scene);

// The column header and one row per scene of the fixed-width table (each ends with "\n"):
// scenario_id, city, focal, tracks, steps, obs(erved steps), lanes, cross(ings), areas.
std::string SceneTableHeader();
std::string SceneTableRow(const Scenario& scene);

// The scene of `path` with id `scenario_id` or, when that is empty, the `scene_index`-th one
// (0-based, load order). std::nullopt and *why ("PATH: no scene #3 (found 2)") when there is
// none. Bad sources are skipped (thrown with load.strict) and recorded in *summary.
std::optional<Scenario> FindScene(const std::string& path, const LoadOptions& load, int scene_index,
                                  const std::string& scenario_id, LoadSummary* summary, std::string* why);

}  // namespace cogdrive::io
