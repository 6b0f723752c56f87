// cogdrive/map/map.h — vector map: lane segments, pedestrian crossings, drivable areas.
//
// Frame and units: the scenario's map frame, metres (see cogdrive/core/scenario.h).
// Lane direction: centreline and both boundaries run in the direction of travel; `left` is
// on the left of that direction. Readers align boundaries before filling these fields.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "cogdrive/core/geometry.h"

namespace cogdrive {

enum class LaneType { kVehicle, kBike, kBus, kUnknown };
const char* ToString(LaneType type);  // "VEHICLE", "BIKE", "BUS", "UNKNOWN"

struct LaneSegment {
  int64_t id = 0;
  LaneType lane_type = LaneType::kVehicle;
  bool is_intersection = false;
  Polyline centerline;      // derived from the boundaries when the source has none
  Polyline left_boundary;   // in the direction of travel
  Polyline right_boundary;
  std::string left_mark_type = "NONE";   // AV2 spelling, e.g. DASHED_WHITE; Lanelet2 mapped
  std::string right_mark_type = "NONE";
  std::vector<int64_t> predecessors;  // may name lanes absent from the map: tolerate
  std::vector<int64_t> successors;
  std::optional<int64_t> left_neighbor;
  std::optional<int64_t> right_neighbor;
  // The legal speed limit (m/s) where the source gives one: SUMO lane `speed`, Lanelet2
  // `speed_limit` regulatory elements and lanelet tags. Argoverse 2 maps carry none.
  std::optional<double> speed_limit_mps;
};

// A pedestrian crossing: two roughly parallel edges of two points each.
struct Crossing {
  int64_t id = 0;
  Vec2 edge1[2];
  Vec2 edge2[2];
  // The crossing as a closed polygon (edge1[0], edge1[1], edge2[1], edge2[0]).
  Polyline Polygon() const;
};

struct DrivableArea {
  int64_t id = 0;
  Polyline boundary;  // implicitly closed (last point connects to the first)
};

struct Map {
  std::vector<LaneSegment> lane_segments;
  std::vector<Crossing> crossings;
  std::vector<DrivableArea> drivable_areas;

  bool Empty() const { return lane_segments.empty(); }
};

// Resamples both boundaries to `num_points` points evenly spaced in arc length and averages
// them, as the Argoverse 2 API's compute_midpoint_line does (it uses 10 points).
Polyline MidpointLine(const Polyline& left, const Polyline& right, int num_points = 10);

}  // namespace cogdrive
