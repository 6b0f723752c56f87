// cogdrive/core/box.h — oriented boxes (vehicle footprints) and their exact separation: what
// the planner's collision constraints, its independent safety check and the closed-loop
// metrics all measure, so that "safe" means the same thing in every one of them.
//
// Frame and units: any 2-D frame, metres, radians (heading CCW from +x).
#pragma once

#include <array>

#include "cogdrive/core/geometry.h"

namespace cogdrive {

// An oriented box: centre, heading, full length (along the heading) and width.
struct OrientedBox {
  Vec2 center;
  double heading = 0.0;
  double length_m = 0.0, width_m = 0.0;
  std::array<Vec2, 4> Corners() const;  // front-left, rear-left, rear-right, front-right
};

// Separating-axis overlap test (touching counts as overlap).
bool BoxesOverlap(const OrientedBox& a, const OrientedBox& b);
// Euclidean gap between two boxes; 0 when they overlap.
double BoxDistance(const OrientedBox& a, const OrientedBox& b);

// Signed separation of two boxes: for disjoint boxes the gap (> 0) and the unit normal from
// b's closest point to a's; for overlapping ones minus the penetration depth (<= 0) along
// the separating-axis direction of least overlap, the normal pointing from b towards a.
struct BoxSeparation {
  double distance = 0.0;  // m; < 0: penetration depth
  Vec2 normal{1.0, 0.0};  // unit, from b towards a
};
BoxSeparation SeparateBoxes(const OrientedBox& a, const OrientedBox& b);

// Distance from point p to segment [a, b].
double PointSegmentDistance(Vec2 p, Vec2 a, Vec2 b);

}  // namespace cogdrive
