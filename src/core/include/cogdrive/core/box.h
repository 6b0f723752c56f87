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

// A box's corners (as OrientedBox::Corners) and its unit axes (along the heading, and to its
// left), computed once: a box that meets many others (the planner's ego at a node, an agent
// at a forecast step) pays its trigonometry once.
struct BoxFrame {
  Vec2 center;
  std::array<Vec2, 4> corners;
  Vec2 axes[2];
  double half_length = 0.0, half_width = 0.0;
  static BoxFrame Of(const OrientedBox& box);
  // The same with forward = (cos, sin) of box.heading already known.
  static BoxFrame Of(const OrientedBox& box, Vec2 forward);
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
// The same on frames (bit for bit the same result as on the boxes). Overlap: the four box
// axes' extents from the half sizes; disjoint boxes: the nearest of the eight corners to the
// other box, each in that box's own frame (no division, no trigonometry).
BoxSeparation SeparateBoxes(const BoxFrame& a, const BoxFrame& b);

// Distance from point p to segment [a, b].
double PointSegmentDistance(Vec2 p, Vec2 a, Vec2 b);

}  // namespace cogdrive
