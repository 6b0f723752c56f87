// cogdrive/planner/safety.h — independent checks of any trajectory (planned, fallback or
// logged) against a multimodal forecast and the vehicle limits, and the braking fallback.
//
// Collision model: the ego and every agent are covered by two circles each (vehicle.h,
// CoverBox); the clearance of a pair is |c_ego - c_agent| - r_ego - r_agent. A trajectory is
// collision-free against a mode when every clearance at every point is >= 0 (the agent's
// mean position at the point's time; covariance is not used here — it tightens the
// planner's own constraints, this check is the plain geometric one).
#pragma once

#include <vector>

#include "cogdrive/planner/problem.h"
#include "cogdrive/planner/vehicle.h"

namespace cogdrive::planner {

struct SafetyReport {
  bool collision_free = true;
  double min_clearance_m = kInf;  // smallest circle clearance seen (kInf without agents)
  int worst_agent = -1, worst_mode = -1;
  double worst_time_s = 0.0;
};

// Checks the points of `trajectory` with t in [t_begin, t_end] against the listed modes
// (all modes when `modes` is empty). The ego footprint comes from `geometry`.
SafetyReport SafetyCheck(const Trajectory& trajectory, const JointForecast& forecast,
                         const EgoGeometry& geometry, const std::vector<int>& modes = {},
                         double t_begin = 0.0, double t_end = kInf);

struct LimitReport {
  bool within_limits = true;
  // Worst slack (limit minus value; negative = violated), per limit.
  double speed_margin = kInf;          // min(v, max_speed - v), m/s
  double acceleration_margin = kInf;   // m/s^2
  double jerk_margin = kInf;           // m/s^3
  double steering_margin = kInf;       // rad
  double steering_rate_margin = kInf;  // rad/s
  double curvature_margin = kInf;      // 1/m
  std::string first_violation;         // "jerk at t=1.30 s" or empty
};

// Every dynamic limit at every point (jerk and steering rate from the stored inputs and from
// finite differences of consecutive points, whichever is larger). tolerance absorbs rounding.
LimitReport CheckLimits(const Trajectory& trajectory, const VehicleLimits& limits,
                        const EgoGeometry& geometry, double tolerance = 1e-6);

// Maximum braking along the corridor's centreline: the ego decelerates with the jerk limit to
// max_deceleration, easing off so that it stops with zero acceleration, and steers (pure
// pursuit, within the steering and steering-rate limits) to follow the centreline shifted by
// its initial lateral offset; the poses follow the bicycle model of vehicle.h, so every
// limit holds. num_steps + 1 points at dt.
Trajectory MaxBrakingAlongPath(const EgoState& ego, const Polyline& path, int num_steps,
                               double dt, const VehicleLimits& limits, const EgoGeometry& geometry);

// True when every number of every point (time, pose, speed, inputs) is finite.
bool AllFinite(const Trajectory& trajectory);

}  // namespace cogdrive::planner
