// cogdrive/generate/sumo_net.h — SUMO road networks (net.xml, as written by netconvert) read
// into the project's Map.
//
// Every SUMO lane that vehicles or bicycles may use becomes a LaneSegment: the lane's shape
// is the centreline; boundaries are the shape offset by +-width/2 (left = +, in the driving
// direction; interior vertices that the offset makes step backwards at sharp kinks dropped); internal junction lanes (edges with function="internal") are included with
// is_intersection = true, so turning paths exist in the map. Successors follow the
// <connection> elements (from-lane -> via internal lane, or -> to-lane when there is no via);
// predecessors are their reverse. SUMO numbers lanes from the right (index 0), so lane k+1 of
// the same edge is the left neighbour of lane k. Sidewalks (pedestrian-only lanes) are left
// out; pedestrian crossings (function="crossing") become Map::crossings; junction outlines
// become drivable areas.
//
// Frame: SUMO's network frame (x east, y north, metres; netconvert's netOffset applied), the
// same frame as FCD output with --fcd-output.geo false.
// Lane ids: 1, 2, ... in document order of the kept lanes (stable for a given file).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <unordered_map>

#include "cogdrive/map/map.h"

namespace cogdrive::generate {

struct SumoNet {
  std::shared_ptr<Map> map;
  std::unordered_map<std::string, int64_t> lane_ids;  // SUMO lane id ("E0_1", ":J0_2_0") -> id
};

// Throws InputError naming the file and element on malformed input.
SumoNet ReadSumoNet(const std::string& net_xml_path);

// `line` offset sideways by `offset` metres (+ = left of the direction of travel), with
// mitred joints (normal averaged at interior vertices).
Polyline OffsetPolyline(const Polyline& line, double offset);

}  // namespace cogdrive::generate
