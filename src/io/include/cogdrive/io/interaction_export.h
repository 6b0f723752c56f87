// cogdrive/io/interaction_export.h — scenes and maps written in the INTERACTION dataset's
// formats, so that our reader (cogdrive/io/interaction.h) and the dataset's own tools open
// them. The inverse of ReadInteractionTracks + ReadLanelet2Map.
//
// Layout (the released dataset's, one scenario name per map):
//   DIR/maps/<name>.osm          Lanelet2 map
//   DIR/train/<name>_train.csv   one case per scene: case_id 1, 2, ... in the order given
//
// Track CSV: case_id,track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,psi_rad,length,width
// with x, y, vx, vy, psi_rad, length, width printed with %.3f (so a read-back value is within
// 0.0005 of the written one). A case is `observed_steps + future_steps` frames around the
// scene's present: frames [num_observed - observed_steps, num_observed + future_steps) of the
// scene (INTERACTION-timed scenes, 10 + 30 steps, are written whole; longer AV2-timed scenes
// keep their last 1 s of history and first 3 s of future). frame_id 1..40, timestamp_ms =
// 100 * frame_id, as the dataset's split files. Track ids: the focal track is 1 (the reader
// takes the lowest-id vehicle valid at every frame as focal, so it stays focal), other
// vehicle-like tracks 2, 3, ... in the scene's order; pedestrians and cyclists "P1", "P2", ...
// with agent_type "pedestrian/bicycle" and empty psi_rad/length/width, as the dataset's
// pedestrian tracks (our reader turns them into pedestrians; set keep_cyclists to write
// cyclists as "bicycle" with heading and size instead). Vehicles are "car" (buses "bus").
//
// Lanelet2 map: every lane segment is a lanelet relation (id = the lane id, subtype road /
// bicycle_lane / bus_lane) with `left` and `right` way members and (write_centerlines) a
// `centerline` member, a way of type "centerline" (Lanelet2 and our reader use it; without it
// both derive a midpoint line, up to ~0.5 m off the original on curved junction lanes,
// whose boundaries differ in length). Each crossing is a crosswalk
// lanelet (ids after the largest lane id). Boundaries that coincide (neighbouring lanes,
// opposite lanes without a median; same points within shared_boundary_tolerance_m, either
// direction) are one way. Way type/subtype from the mark types (SOLID_WHITE -> line_thin
// solid, DASHED_YELLOW -> line_thin dashed color=yellow, DOUBLE_SOLID_ -> solid_solid, ...;
// NONE, UNKNOWN and empty -> virtual). Successors are not stored in Lanelet2: they follow
// from shared end points, so the boundary end points of a lane and its successors are
// snapped to one node (their mean) when within snap_tolerance_m. Nodes carry lat/lon (the
// inverse of the reader's projection: UTM zone of the origin longitude, WGS84, plus the
// projected origin) and local_x/local_y tags (metres, the map frame), printed with 10
// decimals (about 0.01 mm) and %.4f.
//
// Every file is written atomically (temporary + rename). Throws ConfigError on invalid
// options or a scene too short for a case, Error when a file cannot be written.
//
//   io::InteractionExportOptions o;
//   io::WriteInteractionScenario("out/interaction", "SUMO_roundabout_s1_t00005", scenes, o);
//   auto back = io::ReadInteractionTracks("out/interaction/train/SUMO_roundabout_s1_t00005_train.csv");
#pragma once

#include <string>
#include <vector>

#include "cogdrive/core/scenario.h"
#include "cogdrive/map/map.h"

namespace cogdrive::io {

struct InteractionExportOptions {
  int observed_steps = 10;  // history frames per case (1 s at 10 Hz, as the dataset)
  int future_steps = 30;    // future frames per case (3 s)
  bool keep_cyclists = false;  // true: cyclists as "bicycle" with psi/length/width
  double origin_lat = 0.0, origin_lon = 0.0;  // projection origin; the reader's default 0, 0
  double snap_tolerance_m = 0.5;             // successor end points closer than this share a node
  double shared_boundary_tolerance_m = 0.05;  // boundaries this close pointwise are one way
  bool write_centerlines = true;              // `centerline` members (exact centrelines)

  bool IsValid(std::string* why) const;
};

// The map as Lanelet2 OSM text (see above).
std::string Lanelet2MapText(const Map& map, const InteractionExportOptions& options = {});

// The scenes as one track CSV, case_id 1.. in order.
std::string InteractionTracksText(const std::vector<Scenario>& scenes,
                                  const InteractionExportOptions& options = {});

// DIR/maps/<name>.osm and DIR/train/<name>_train.csv; the scenes must share one map (the
// first scene's is written). Returns the CSV path.
std::string WriteInteractionScenario(const std::string& dir, const std::string& name,
                                     const std::vector<Scenario>& scenes,
                                     const InteractionExportOptions& options = {});

}  // namespace cogdrive::io
