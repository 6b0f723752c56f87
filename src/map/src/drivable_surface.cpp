#include "cogdrive/map/drivable_surface.h"

#include <algorithm>
#include <limits>
#include <unordered_map>

#include "cogdrive/core/box.h"
#include "cogdrive/map/polyline.h"

namespace cogdrive {

DrivableSurface::DrivableSurface(const Map* map) {
  if (!map) return;
  for (const auto& a : map->drivable_areas)
    if (a.boundary.size() >= 3) Add(a.boundary);
  std::unordered_map<int64_t, size_t> ring_of;  // lane id -> its ring
  std::vector<const LaneSegment*> lanes;
  for (const auto& lane : map->lane_segments) {
    if (lane.left_boundary.size() < 2 || lane.right_boundary.size() < 2) continue;
    Polyline ring = lane.left_boundary;
    const Polyline right = Reversed(lane.right_boundary);
    ring.insert(ring.end(), right.begin(), right.end());
    ring_of[lane.id] = rings_.size();
    lanes.push_back(&lane);
    Add(ring);
  }
  for (const LaneSegment* lane : lanes) {
    std::vector<size_t> chain = {ring_of.at(lane->id)};
    for (const auto* ids : {&lane->predecessors, &lane->successors})
      for (int64_t id : *ids)
        if (const auto it = ring_of.find(id); it != ring_of.end()) chain.push_back(it->second);
    lane_chain_.push_back(std::move(chain));
  }
}

bool DrivableSurface::RingContains(size_t i, Vec2 p, double tolerance) const {
  const Bounds& b = bounds_[i];
  if (p.x < b.lo.x - tolerance || p.x > b.hi.x + tolerance || p.y < b.lo.y - tolerance ||
      p.y > b.hi.y + tolerance)
    return false;
  const Polyline& r = rings_[i];
  bool inside = false;
  double d = std::numeric_limits<double>::infinity();
  for (size_t k = 0, j = r.size() - 1; k < r.size(); j = k++) {
    if ((r[k].y > p.y) != (r[j].y > p.y) &&
        p.x < (r[j].x - r[k].x) * (p.y - r[k].y) / (r[j].y - r[k].y) + r[k].x)
      inside = !inside;
    d = std::min(d, PointSegmentDistance(p, r[j], r[k]));
  }
  return inside || d <= tolerance;
}

bool DrivableSurface::Contains(Vec2 p, double tolerance) const {
  for (size_t i = 0; i < rings_.size(); ++i)
    if (RingContains(i, p, tolerance)) return true;
  return false;
}

bool DrivableSurface::WithinOneLane(const std::vector<Vec2>& points, double tolerance) const {
  if (lane_chain_.empty()) return true;
  return std::any_of(lane_chain_.begin(), lane_chain_.end(), [&](const std::vector<size_t>& chain) {
    return std::all_of(points.begin(), points.end(), [&](Vec2 p) {
      return std::any_of(chain.begin(), chain.end(), [&](size_t ring) { return RingContains(ring, p, tolerance); });
    });
  });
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
