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

 private:
  struct Bounds {
    Vec2 lo, hi;
  };
  void Add(const Polyline& ring);
  std::vector<Polyline> rings_;
  std::vector<Bounds> bounds_;
};

}  // namespace cogdrive
