// cogdrive/map/polyline.h — arc-length operations on 2-D polylines.
//
// Units: metres. Arc length s is measured from the first vertex along the polyline.
// A polyline needs at least two points for any of these; with fewer they return an empty
// or default result (documented per function), never NaN.
#pragma once

#include <vector>

#include "cogdrive/core/geometry.h"

namespace cogdrive {

// Cumulative arc length at each vertex: s[0] = 0, s.back() = total length.
std::vector<double> CumulativeLength(const Polyline& line);
double Length(const Polyline& line);

// Point at arc length s, clamped to [0, length]. A single-point line returns that point.
Vec2 Interpolate(const Polyline& line, double s);
// Tangent heading (rad) at arc length s, clamped; 0 for degenerate lines.
double HeadingAt(const Polyline& line, double s);

// `n` points evenly spaced in arc length from start to end (n >= 2). Degenerate input
// (fewer than 2 points or zero length) is repeated n times.
Polyline Resample(const Polyline& line, int n);
// Points every `spacing_m` metres from start, the end point included.
Polyline ResampleBySpacing(const Polyline& line, double spacing_m);

struct Projection {
  double s = 0.0;             // arc length of the closest point, metres
  double lateral = 0.0;       // signed offset, + to the left of the direction of travel
  double distance = 0.0;      // |lateral| unless the closest point is an end point
  Vec2 point;                 // closest point on the polyline
  int segment = 0;            // index i of the closest segment [i, i+1]
};
// Closest point on the polyline to p.
Projection Project(const Polyline& line, Vec2 p);
// Closest point among the segments that overlap arc lengths [s_lo, s_hi] (tracking a moving
// point along a path that comes back near itself, where the global closest point can jump);
// distance is +inf when no segment overlaps.
Projection ProjectWithin(const Polyline& line, Vec2 p, double s_lo, double s_hi);

// ProjectWithin for many points on one line: the segments' lengths once, then only the
// segments in [s_lo, s_hi] are visited (binary search). The same results, bit for bit, as
// ProjectWithin / Project on the line. Keeps a pointer: `line` must outlive it, unchanged.
class IndexedPolyline {
 public:
  explicit IndexedPolyline(const Polyline& line);
  Projection ProjectWithin(Vec2 p, double s_lo, double s_hi) const;
  Projection Project(Vec2 p) const;
  double length() const { return s_.empty() ? 0.0 : s_.back(); }

 private:
  const Polyline* line_;
  std::vector<double> s_, len_;  // s_[i]: arc length at vertex i as ProjectWithin sums it
};

Polyline Reversed(const Polyline& line);

}  // namespace cogdrive
