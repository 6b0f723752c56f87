// cogdrive/io/av2.h — Argoverse 2 motion-forecasting scenarios (parquet + map JSON).
//
// Layout: <dir>/scenario_<id>.parquet + <dir>/log_map_archive_<id>.json (one folder per
// scenario). Frame: AV2 city frame, metres. 110 steps at 10 Hz, 50 observed.
// Throws cogdrive::InputError naming the file and the field on any malformed input.
#pragma once

#include <memory>
#include <string>

#include "cogdrive/core/scenario.h"
#include "cogdrive/map/map.h"

namespace cogdrive::io {

struct Av2ReadOptions {
  // Points of the derived centreline, as the official API (NUM_CENTERLINE_INTERP_PTS = 10).
  int centerline_points = 10;
  // Load the map (false: tracks only, scenario.map stays null).
  bool load_map = true;
};

// Reads the map JSON. Centrelines are always derived from the boundaries (the official API
// ignores a file's `centerline`), so files without one work.
std::shared_ptr<Map> ReadAv2Map(const std::string& json_path, const Av2ReadOptions& options = {});

// The map next to a scenario parquet: log_map_archive_<id>.json, or the only
// log_map_archive_*.json in the folder. Throws InputError when none is found.
std::string FindAv2MapFor(const std::string& parquet_path);

// Reads a scenario parquet (path to the file or to its folder) and its map.
Scenario ReadAv2Scenario(const std::string& path, const Av2ReadOptions& options = {});

}  // namespace cogdrive::io
