// Private: the reference path resampled at a fixed spacing in the planner's local frame, with
// the corridor half-widths at every sample, and a warm-started projection.
#pragma once

#include <vector>

#include "cogdrive/core/geometry.h"
#include "cogdrive/planner/problem.h"

namespace cogdrive::planner {

class ReferencePath {
 public:
  struct Point {
    double s = 0.0;          // arc length, m
    Vec2 point;              // closest point on the path (extended beyond its ends)
    double heading = 0.0;    // path heading there, rad
    Vec2 normal;             // unit left normal
    double lateral = 0.0;    // signed offset of the query, + left
    double left = 0.0;       // distance from the path to the left boundary, m
    double right = 0.0;      // distance from the path to the right boundary, m
  };
  // Resamples corridor.centerline (minus `origin`) every spacing_m metres.
  void Build(const Corridor& corridor, Vec2 origin, double spacing_m,
             double max_lateral_accel = 3.0, double comfort_decel = 2.0);
  // Projection of p; *hint is the segment to start the local search from (updated).
  Point Project(Vec2 p, int* hint) const;
  // Projection of p onto the nearest stretch of the whole path: a coarse scan (every ~4 m)
  // picks the start of the local search, so a point far from the path's start is not caught
  // in a local minimum of the distance (a crossing road, the other leg of a turn). *hint
  // receives the segment, for later local searches near p.
  Point ProjectNearest(Vec2 p, int* hint) const;
  double length() const { return s_.empty() ? 0.0 : s_.back(); }
  // Speed cap at arc length s (m/s): sqrt(max_lateral_accel / |curvature|) of the path,
  // lowered ahead of curves so that braking at comfort_decel reaches it (set by Build).
  double SpeedCap(double s) const;
  // The constant deceleration (m/s^2, >= 0) that takes speed v0 at arc length s0 under the
  // curvature cap of every point ahead (before the lead-in pass; a point closer than 1 m
  // counts as 1 m away): what an ego already faster than SpeedCap must brake at, uniformly.
  double RequiredDeceleration(double s0, double v0) const;
  // Point (and heading) at arc length s, clamped.
  Vec2 PointAt(double s) const;
  int num_segments() const { return static_cast<int>(p_.size()) - 1; }

 private:
  std::vector<Vec2> p_;
  std::vector<double> s_, left_, right_, heading_, speed_cap_;
  std::vector<double> raw_cap_;  // the cap of each point's own curvature (no lead-in)
};

}  // namespace cogdrive::planner
