// cogdrive/io/interaction.h — INTERACTION dataset track CSVs + Lanelet2 OSM maps.
//
// Track files: track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,psi_rad,length,width
// (optionally a leading case_id; pedestrian files have string ids and no psi/length/width).
// Metres in the map frame, m/s, rad, 10 Hz.
// Maps: Lanelet2 OSM. Node coordinates from local_x/local_y tags when every node has them,
// else lat/lon projected as the dataset's tools do: UTM (WGS84) of the zone of the origin
// longitude, minus the projected origin (default origin lat 0, lon 0).
// Boundaries are aligned by their roles (left on the left of the direction of travel),
// as Lanelet2 does; the centreline is the midpoint line of the aligned boundaries;
// successors are lanelets whose boundaries start where this one's end.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "cogdrive/core/scenario.h"
#include "cogdrive/map/map.h"

namespace cogdrive::io {

struct InteractionReadOptions {
  int observed_steps = 10;  // 1 s at 10 Hz
  int future_steps = 30;    // 3 s
  // Files without case_id are cut into windows of observed+future frames, this many frames
  // apart.
  int window_stride = 40;
  std::string map_path;     // explicit map; empty = find it from the dataset layout
  double origin_lat = 0.0, origin_lon = 0.0;  // projection origin (dataset default 0, 0)
  int centerline_points = 0;  // 0: as many as the longer aligned boundary has
  // A file vx/vy that disagrees with the position differences by more than this (m/s) is
  // replaced by the finite-difference velocity and reported as a warning.
  double velocity_tolerance_mps = 1.0;
};

std::shared_ptr<Map> ReadLanelet2Map(const std::string& osm_path,
                                     const InteractionReadOptions& options = {});

// The map of a track file, by scenario name, in either dataset layout:
//   recorded_trackfiles/<scenario>/vehicle_tracks_NNN.csv -> maps/<scenario>.osm
//   train/<scenario>_train.csv, val/<scenario>_val.csv    -> maps/<scenario>.osm
// Throws InputError listing the places looked at when none exists.
std::string FindInteractionMapFor(const std::string& csv_path);

// All cases of a track file as scenes (map loaded once and shared). Warnings (e.g. replaced
// velocities) are appended to *warnings when given.
std::vector<Scenario> ReadInteractionTracks(const std::string& csv_path,
                                            const InteractionReadOptions& options = {},
                                            std::vector<std::string>* warnings = nullptr);

}  // namespace cogdrive::io
