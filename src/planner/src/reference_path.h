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
  // Resamples corridor.centerline (minus `origin`) every spacing_m metres. max_lateral_accel
  // 0: no speed cap (SpeedCap is unbounded; paths that are only tracked laterally). An empty
  // boundary gives half-widths of 0 on its side (paths without a corridor of their own: the
  // nominal and the nudge; projecting every sample onto a boundary is O(samples x vertices)).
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
  // lowered ahead of curves so that braking at comfort_decel reaches it (set by Build); past
  // the start set by SetStart, never below the start's uniform deceleration.
  double SpeedCap(double s) const;
  // The constant deceleration (m/s^2, >= 0) that takes speed v0 at arc length s0 under the
  // curvature cap of every point ahead (before the lead-in pass; a point closer than 1 m
  // counts as 1 m away): what an ego already faster than SpeedCap must brake at, uniformly.
  double RequiredDeceleration(double s0, double v0) const;
  // The ego at arc length s0 with speed v0: when it is already above the cap's lead-in, the
  // cap beyond s0 becomes at least the speed of braking uniformly at RequiredDeceleration
  // (a step down to the lead-in would brake hard at once); else the cap stays as built.
  void SetStart(double s0, double v0);
  // Point (and heading) at arc length s, clamped.
  Vec2 PointAt(double s) const;
  int num_segments() const { return static_cast<int>(p_.size()) - 1; }

 private:
  std::vector<Vec2> p_;
  std::vector<double> s_, left_, right_, heading_, speed_cap_;
  std::vector<double> raw_cap_;  // the cap of each point's own curvature (no lead-in)
  double start_s_ = 0.0, start_v_ = 0.0, start_deceleration_ = 0.0;  // SetStart (0: none)
};

}  // namespace cogdrive::planner
