// cogdrive/planner/testing/scenes.h — test fixtures, not part of the planner library
// (target cogdrive::planner_testing): small constructed scenes (map frame = a straight road
// along +x, lane centred on y = 0, metres and seconds) used by the tests and the benchmark. Agents move along straight or polyline paths with a given
// initial speed and constant acceleration (speed kept within [0, v_max]); each mode's
// covariance grows linearly in time. `time_offset_s` shifts every forecast forward (the
// scene as seen time_offset_s later), for closed-loop replanning.
#pragma once

#include <string>
#include <vector>

#include "cogdrive/planner/problem.h"

namespace cogdrive::planner {

// A straight corridor from x = x_begin to x_end, centreline y = 0, total width lane_width_m.
Corridor StraightCorridor(double x_begin, double x_end, double lane_width_m = 3.5);

// Forecast states of an agent following `path` from arc length s0 with speed v0 and
// acceleration accel (speed clamped to [0, v_max]), at (t + 1) * dt for t < num_steps,
// shifted by time_offset_s; position std sigma0 + sigma_rate * time.
std::vector<ForecastState> AgentAlongPath(const Polyline& path, double s0, double v0,
                                           double accel, double v_max, int num_steps, double dt,
                                           double time_offset_s = 0.0, double sigma0 = 0.1,
                                           double sigma_rate = 0.1);

// Ego at x = 0 doing 10 m/s towards +x; a vehicle from the right (x = 30, y = -25) heading
// +y at 8 m/s. Mode 0 "yield" (p = 0.5): it brakes to stop before the road; mode 1 "go"
// (p = 0.5): it crosses at constant speed, occupying the ego lane around t = 2.5-4 s.
PlanningProblem CrossingScene(int num_steps = 50, double time_offset_s = 0.0);

// Ego at x = 0 doing 12 m/s; a vehicle on an on-ramp (y = -4.5) at x = 12, 10 m/s.
// Mode 0 "merge ahead" (p = 0.6): it moves into the ego lane between x = 25 and 45;
// mode 1 "stay" (p = 0.4): it brakes on the ramp and stops at its end.
PlanningProblem MergeScene(int num_steps = 50, double time_offset_s = 0.0);

// An ego at the origin doing ego_v towards +x (also the desired speed) on a straight
// corridor from x_begin to x_end, one agent of length x width m (id `id`) moving along +x
// from x0 at v (K = 1, dt 0.1 s, position std sigma0).
PlanningProblem OneAgentAhead(double ego_v, double x_begin, double x_end, const char* id,
                              double length_m, double width_m, double x0, double v,
                              int num_steps = 50, double sigma0 = 0.1);

// A wide static obstacle blocking the lane 9 m ahead of an ego doing 15 m/s: no trajectory
// within the limits avoids it.
PlanningProblem BlockedScene(int num_steps = 50);

// The benchmark scene: three agents (a crossing vehicle, a lead vehicle, an oncoming one),
// num_modes joint modes with distinct timings and decreasing probabilities.
PlanningProblem BenchmarkScene(int num_modes, int num_steps, double time_offset_s = 0.0);

}  // namespace cogdrive::planner
