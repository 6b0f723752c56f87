#include "cogdrive/map/drivable_surface.h"

#include <algorithm>
#include <limits>

#include "cogdrive/core/box.h"
#include "cogdrive/map/polyline.h"

namespace cogdrive {

DrivableSurface::DrivableSurface(const Map* map) {
  if (!map) return;
  for (const auto& a : map->drivable_areas)
    if (a.boundary.size() >= 3) Add(a.boundary);
  for (const auto& lane : map->lane_segments) {
    if (lane.left_boundary.size() < 2 || lane.right_boundary.size() < 2) continue;
    Polyline ring = lane.left_boundary;
    const Polyline right = Reversed(lane.right_boundary);
    ring.insert(ring.end(), right.begin(), right.end());
    Add(ring);
  }
}

bool DrivableSurface::Contains(Vec2 p, double tolerance) const {
  for (size_t i = 0; i < rings_.size(); ++i) {
    const Bounds& b = bounds_[i];
    if (p.x < b.lo.x - tolerance || p.x > b.hi.x + tolerance || p.y < b.lo.y - tolerance ||
        p.y > b.hi.y + tolerance)
      continue;
    const Polyline& r = rings_[i];
    bool inside = false;
    double d = std::numeric_limits<double>::infinity();
    for (size_t k = 0, j = r.size() - 1; k < r.size(); j = k++) {
      if ((r[k].y > p.y) != (r[j].y > p.y) &&
          p.x < (r[j].x - r[k].x) * (p.y - r[k].y) / (r[j].y - r[k].y) + r[k].x)
        inside = !inside;
      d = std::min(d, PointSegmentDistance(p, r[j], r[k]));
    }
    if (inside || d <= tolerance) return true;
  }
  return false;
}

void DrivableSurface::Add(const Polyline& ring) {
  Bounds b{ring[0], ring[0]};
  for (const Vec2& p : ring) {
    b.lo = {std::min(b.lo.x, p.x), std::min(b.lo.y, p.y)};
    b.hi = {std::max(b.hi.x, p.x), std::max(b.hi.y, p.y)};
  }
  rings_.push_back(ring);
  bounds_.push_back(b);
}

}  // namespace cogdrive
