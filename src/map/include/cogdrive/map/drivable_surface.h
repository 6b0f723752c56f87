// cogdrive/map/drivable_surface.h — where a vehicle may be: the union of a map's
// drivable-area polygons and its lane polygons (left boundary + reversed right boundary;
// some maps have drivable areas for junctions only). Used by the closed-loop metrics
// (off-drivable time) and the generator's parked cars (which must stand off it).
//
// Frame and units: the map's frame, metres.
#pragma once

#include <vector>

#include "cogdrive/core/geometry.h"
#include "cogdrive/map/map.h"

namespace cogdrive {

class DrivableSurface {
 public:
  explicit DrivableSurface(const Map* map);  // nullptr: empty
  bool empty() const { return rings_.empty(); }
  // Inside some polygon, or within `tolerance` (m) of one's boundary.
  bool Contains(Vec2 p, double tolerance) const;
  // True when one lane, with its predecessors and successors (the same lane across segment
  // joins), holds every point (each inside or within `tolerance` of the lane polygon of one of
  // them); also true when the map has no lanes. False: the points straddle lanes side by
  // side, or lie off every lane (nuPlan's "ego in multiple lanes", with off-drivable).
  bool WithinOneLane(const std::vector<Vec2>& points, double tolerance) const;

 private:
  struct Bounds {
    Vec2 lo, hi;
  };
  void Add(const Polyline& ring);
  bool RingContains(size_t ring, Vec2 p, double tolerance) const;
  std::vector<Polyline> rings_;
  std::vector<Bounds> bounds_;
  std::vector<std::vector<size_t>> lane_chain_;  // per lane: its ring and its neighbours' along it
};

}  // namespace cogdrive
