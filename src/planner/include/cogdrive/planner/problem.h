// cogdrive/planner/problem.h — what the planner consumes: the ego state, a reference path
// with its corridor (from the lane graph, never the ego's logged future), the desired speed,
// the ego's own multimodal forecast (optional: the nominal) and a joint multimodal forecast
// of the other agents (cogdrive::JointForecast, produced by any predictor; plain C++).
//
// Frame and units everywhere: the map frame, metres, seconds, radians (CCW from +x), m/s.
// Time t = 0 is the planning instant (the ego state's time).
//
// Example (the `cogdrive plan` command does this):
//   LaneGraph graph(map);
//   auto lane = graph.NearestLane({ego.x, ego.y}, 5.0, ego.heading);
//   auto route = graph.RouteAlongSuccessors(lane->lane_id, 150.0, lane->s);
//   PlanningProblem problem;
//   problem.ego = ego;
//   problem.corridor = *CorridorFromRoute(graph, route);
//   problem.desired_speed_mps = 12.0;
//   problem.forecast = predictor->Predict({&scenario, step, {}, 60});  // cogdrive::JointForecast
//   problem.ego_forecast = TakeEgoForecast(&problem.forecast, ego_id);  // the ego's own modes
//   PlanSummary plan = planner.Plan(problem);
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "cogdrive/core/forecast.h"
#include "cogdrive/core/geometry.h"

namespace cogdrive {
class LaneGraph;
}

namespace cogdrive::planner {

// The ego at t = 0. (x, y) is the centre of the ego's bounding box.
struct EgoState {
  double x = 0.0, y = 0.0;      // m
  double v = 0.0;               // m/s, along the heading (>= 0)
  double heading = 0.0;         // rad
  double acceleration = 0.0;    // m/s^2; 0 when not tracked
  double steering = 0.0;        // front-wheel angle, rad (+ left); 0 when not tracked
};

// The forecast is the project-wide cogdrive::JointForecast (cogdrive/core/forecast.h): mode k
// of every agent together is one joint future with probability mode_probabilities[k]; step t
// of a mode is the agent's state at (t + 1) * dt_s after the planning instant. The planner
// reads it through JointForecast::At (linear interpolation, nearest step held at the ends).

// The drivable corridor along the reference path: left / right boundaries in the direction
// of travel (both run from the start to the end of the path, roughly parallel to it).
struct Corridor {
  Polyline centerline;  // the reference path the ego should follow
  Polyline left_boundary;
  Polyline right_boundary;
};

// The corridor of a lane route: concatenated centrelines and boundaries of its lanes.
// Inside intersections lane boundaries are virtual (unpainted, the whole junction is
// drivable): intersection_widening_m moves them outward by that much on each side.
// Elsewhere, crossable_widening_m moves a boundary outward where a driver may cross it: a
// neighbour lane lies beyond it (either direction; the collision rows keep the ego clear of
// its traffic) and its mark may be crossed (CrossableMark). A solid line, or a kerb (no
// neighbour), stays where it is. This is the room a driver takes beyond the lane to pass a
// parked car in a narrow street (docs/PLANNER.md *Room beyond a crossable lane line*).
// std::nullopt when the route is empty or names a lane absent from the map.
std::optional<Corridor> CorridorFromRoute(const LaneGraph& graph,
                                          const std::vector<int64_t>& route,
                                          double intersection_widening_m = 0.0,
                                          double crossable_widening_m = 0.0);
// True for the lane marks a driver may cross (Argoverse 2 spelling, as map.h stores every
// source's): none painted, dashed (white or yellow), double dashed. Solid, double solid and
// the mixed dash-solid marks (which side is dashed is not recorded) are not.
bool CrossableMark(const std::string& mark_type);

// The ego's own multimodal forecast: what the predictor expects the ego to do (the paper's
// Y^k_ego). Mode k with probability probabilities[k]; step t of a mode is the ego's predicted
// state at (t + 1) * dt_s after the planning instant, map frame, covariance in m^2. When its
// K equals the agents' forecast's K, mode k is the ego's part of joint mode k.
// The planner builds from it the nominal trajectory X̄(t) = sum_k p_k Y^k(t) (the initial
// guess and the QP's tracking reference; a branch tracks the mean over its own modes) and
// the corridor back-off (the ego's predicted lateral standard deviation). Empty (no modes):
// the lane reference and the hand-set ego_lateral_std_* of PlannerOptions instead.
struct EgoForecast {
  double dt_s = 0.1;
  std::vector<double> probabilities;             // [K], >= 0, summing to 1
  std::vector<std::vector<ForecastState>> modes; // [K][T]
  bool empty() const { return modes.empty(); }
  // Probability-weighted mean over `modes` (all when empty) at t_s (linear interpolation,
  // held at the ends; t_s <= 0 gives the first step), and the mean of their covariances.
  ForecastState Mean(double t_s, const std::vector<int>& modes_subset = {}) const;
  bool IsValid(std::string* why) const;
};

// The ego's part of a joint forecast (the track `ego_id`, removed from *forecast), as an
// EgoForecast; empty when the forecast has no such track.
EgoForecast TakeEgoForecast(JointForecast* forecast, const std::string& ego_id);

struct PlanningProblem {
  EgoState ego;
  Corridor corridor;
  double desired_speed_mps = 10.0;
  JointForecast forecast;  // the other agents; origin = the planning instant (origin_step not read)
  EgoForecast ego_forecast;  // optional: the ego's own predicted modes (see EgoForecast)

  // Malformed input (non-finite numbers, a path of fewer than 2 points, an inconsistent
  // forecast) — the planner throws cogdrive::ConfigError naming the field.
  bool IsValid(std::string* why) const;
};

// One planned state, with the inputs applied from it to the next one.
struct TrajectoryPoint {
  double t = 0.0;                      // s from the planning instant
  double x = 0.0, y = 0.0;             // m, box centre
  double v = 0.0;                      // m/s
  double heading = 0.0;                // rad
  double acceleration = 0.0;           // m/s^2
  double steering = 0.0;               // rad
  double jerk = 0.0;                   // m/s^3, applied on [t, t + dt]
  double steering_rate = 0.0;          // rad/s, applied on [t, t + dt]
};
using Trajectory = std::vector<TrajectoryPoint>;

}  // namespace cogdrive::planner
