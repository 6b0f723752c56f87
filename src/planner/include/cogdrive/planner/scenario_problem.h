// cogdrive/planner/scenario_problem.h — a PlanningProblem from a recorded scene at one step:
// the ego's state from its track, the reference path and corridor from a lane route of the
// map (never the ego's logged future), the desired speed, the forecast of the agents near
// the ego and the ego's own forecast (the planner's nominal). What `cogdrive plan` and the real-data tests use.
//
// Example:
//   ScenarioProblemOptions o;                               // ego = scenario.ego_track_id
//   auto ids = ForecastTracks(scenario, 49, o);                   // the ego first, then its neighbours
//   JointForecast f = predictor->Predict({&scenario, 49, ids, 50});
//   std::string why;
//   auto problem = ProblemFromScenario(scenario, 49, f, o, &why);  // nullopt: why says
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "cogdrive/core/fields.h"
#include "cogdrive/core/forecast.h"
#include "cogdrive/core/scenario.h"
#include "cogdrive/map/map.h"
#include "cogdrive/planner/problem.h"

namespace cogdrive::planner {

struct ScenarioProblemOptions : Fields<ScenarioProblemOptions> {
  std::string ego_id;              // empty: the scenario's ego track (AV2: "AV")
  double target_speed_mps = -1.0;  // desired speed; < 0: automatic (TargetSpeed)
  double min_auto_speed_mps = 3.0;   // the automatic target's floor where the map has a limit
  // Where the map has no limit (Argoverse 2): the automatic target's floor, an urban cruise
  // (DATA.md's 8 m/s). The ego's speed at the start says little about what it wants: an AV
  // pulling away at 1.6 m/s had crawled at 3 m/s into a crossing car (docs/PLANNER.md
  // *A target speed where the map gives none*).
  double default_speed_mps = 8.0;
  double max_auto_speed_mps = 15.0;  // the automatic target's ceiling where the map has no limit
  bool use_speed_limits = true;      // the ego lane's speed limit, where the map has one, is the ceiling
  double lane_search_radius_m = 5.0;  // the ego's lane: nearest (with heading) within this
  double route_length_m = 150.0;      // route ahead of the ego along successors, m
  double intersection_widening_m = 1.0;  // virtual lane boundaries in junctions moved out (CorridorFromRoute)
  // Lane boundaries a driver may cross (a neighbour lane beyond, a dashed or unpainted
  // mark) moved out by this much, m (CorridorFromRoute); 0: the lane's own boundaries. The
  // default since 2026-12-25: a driver passes a car parked into a narrow lane partly over
  // the line (docs/PLANNER.md *Room beyond a crossable lane line*).
  double crossable_widening_m = 1.0;
  double agent_radius_m = 60.0;       // agents considered: within this of the ego at the step
  // Followers are left out: agents behind the ego (their centre more than half an ego
  // length behind its centre), within follower_lateral_m of its axis and heading within
  // 45 deg of it. They yield to the ego; planning against their forecasts (which run into
  // a braking ego) would only make every plan infeasible.
  bool ignore_followers = true;
  double follower_lateral_m = 2.0;
  double ego_length_m = 4.8;
  bool IsValid(std::string* why) const;
  // The field list (core/fields.h) of what a config file sets; ego_id, target_speed_mps and
  // ego_length_m are the run's (SimOptions, the plant's geometry).
  template <class Self, class F>
  static void VisitFields(Self& o, F& f) {
    f("min_auto_speed_mps", o.min_auto_speed_mps);
    f("default_speed_mps", o.default_speed_mps);
    f("max_auto_speed_mps", o.max_auto_speed_mps);
    f("use_speed_limits", o.use_speed_limits);
    f("lane_search_radius_m", o.lane_search_radius_m);
    f("route_length_m", o.route_length_m);
    f("intersection_widening_m", o.intersection_widening_m);
    f("crossable_widening_m", o.crossable_widening_m);
    f("agent_radius_m", o.agent_radius_m);
    f("ignore_followers", o.ignore_followers);
    f("follower_lateral_m", o.follower_lateral_m);
  }
};

// Ids of the tracks valid at `step` within options.agent_radius_m of the ego (the ego and,
// with ignore_followers, its followers excluded), nearest first: the agents to forecast.
// Throws cogdrive::Error when the ego track is missing or invalid at `step`.
std::vector<std::string> NearbyAgents(const Scenario& scenario, int step,
                                      const ScenarioProblemOptions& options);

// The tracks to forecast for planning: the ego itself first (its own predicted modes are the
// planner's nominal, PlanningProblem::ego_forecast), then NearbyAgents.
std::vector<std::string> ForecastTracks(const Scenario& scenario, int step,
                                        const ScenarioProblemOptions& options);

// The desired speed (m/s): `given_mps` where >= 0 (*source "given"); else the ego's speed
// `ego_speed_mps` clamped to [min_auto_speed_mps, the speed limit of `ego_lane`] (the lane
// the ego starts on) where the map gives one and options.use_speed_limits ("speed limit"),
// else to [default_speed_mps, max_auto_speed_mps] ("ego speed"; Argoverse 2 maps carry no
// limits). A ceiling below the floor wins. *source is optional.
double TargetSpeed(double given_mps, double ego_speed_mps, const LaneSegment* ego_lane,
                   const ScenarioProblemOptions& options, std::string* source = nullptr);

// The corridor of a lane route with the options' widenings (CorridorFromRoute with
// intersection_widening_m and crossable_widening_m): what `plan` and `sim` plan in.
std::optional<Corridor> RouteCorridor(const LaneGraph& graph, const std::vector<int64_t>& route,
                                      const ScenarioProblemOptions& options);

// The ego track's id under `options` (options.ego_id or the scenario's ego track).
std::string EgoId(const Scenario& scenario, const ScenarioProblemOptions& options);

// The problem at observed step `step`; `forecast` (origin = step) is copied in, the ego's own
// track moved out of it into problem.ego_forecast. std::nullopt with *why when there is no answer: the ego is not on a lane
// of the map, or the route has no usable corridor. Throws cogdrive::Error for malformed
// input (invalid options, a step out of range, no map, the ego missing or invalid there).
std::optional<PlanningProblem> ProblemFromScenario(const Scenario& scenario, int step,
                                                   const JointForecast& forecast,
                                                   const ScenarioProblemOptions& options,
                                                   std::string* why);

}  // namespace cogdrive::planner
