#include "cogdrive/planner/scenario_problem.h"

#include <algorithm>
#include <cmath>

#include "cogdrive/core/error.h"
#include "cogdrive/map/lane_graph.h"

namespace cogdrive::planner {

namespace {

const AgentState& EgoStateAt(const Scenario& scenario, int step, const std::string& ego_id) {
  if (step < 0 || step >= scenario.num_timesteps)
    throw Error("scenario " + scenario.id + ": step " + std::to_string(step) +
                " out of range [0, " + std::to_string(scenario.num_timesteps) + ")");
  const Track* ego = scenario.FindTrack(ego_id);
  if (!ego) throw Error("scenario " + scenario.id + ": no ego track '" + ego_id + "'");
  const AgentState& s = ego->states[step];
  if (!s.valid)
    throw Error("scenario " + scenario.id + ": ego track '" + ego_id + "' not valid at step " +
                std::to_string(step));
  return s;
}

}  // namespace

bool ScenarioProblemOptions::IsValid(std::string* why) const {
  auto fail = [why](const char* msg) {
    if (why) *why = msg;
    return false;
  };
  if (!std::isfinite(target_speed_mps)) return fail("target_speed_mps: must be finite");
  if (!(min_auto_speed_mps >= 0) || !(max_auto_speed_mps >= min_auto_speed_mps) ||
      !std::isfinite(max_auto_speed_mps))
    return fail("min_auto_speed_mps/max_auto_speed_mps: need 0 <= min <= max, finite");
  if (!(default_speed_mps >= 0) || !(default_speed_mps <= max_auto_speed_mps))
    return fail("default_speed_mps: need 0 <= default_speed_mps <= max_auto_speed_mps");
  if (!(lane_search_radius_m > 0) || !std::isfinite(lane_search_radius_m))
    return fail("lane_search_radius_m: must be finite and > 0");
  if (!(route_length_m > 0) || !std::isfinite(route_length_m))
    return fail("route_length_m: must be finite and > 0");
  if (!(agent_radius_m >= 0) || !std::isfinite(agent_radius_m))
    return fail("agent_radius_m: must be finite and >= 0");
  if (!(intersection_widening_m >= 0) || !std::isfinite(intersection_widening_m))
    return fail("intersection_widening_m: must be finite and >= 0");
  if (!(crossable_widening_m >= 0) || !std::isfinite(crossable_widening_m))
    return fail("crossable_widening_m: must be finite and >= 0");
  if (!(follower_lateral_m >= 0) || !(ego_length_m > 0) || !std::isfinite(follower_lateral_m) ||
      !std::isfinite(ego_length_m))
    return fail("follower_lateral_m/ego_length_m: must be finite, >= 0 / > 0");
  return true;
}

std::string EgoId(const Scenario& scenario, const ScenarioProblemOptions& options) {
  return options.ego_id.empty() ? scenario.ego_track_id : options.ego_id;
}

std::vector<std::string> NearbyAgents(const Scenario& scenario, int step,
                                      const ScenarioProblemOptions& options) {
  const std::string ego_id = EgoId(scenario, options);
  const AgentState& ego = EgoStateAt(scenario, step, ego_id);
  const Vec2 axis{std::cos(ego.heading), std::sin(ego.heading)};
  std::vector<std::pair<double, std::string>> near;
  for (const Track& t : scenario.tracks) {
    if (t.id == ego_id || step >= static_cast<int>(t.states.size())) continue;
    const AgentState& s = t.states[step];
    if (!s.valid) continue;
    const Vec2 d = s.position() - ego.position();
    if (Norm(d) > options.agent_radius_m) continue;
    const bool follower = Dot(d, axis) < -0.5 * options.ego_length_m &&
                          std::abs(Cross(axis, d)) < options.follower_lateral_m &&
                          std::abs(WrapAngle(s.heading - ego.heading)) < 0.25 * kPi;
    if (options.ignore_followers && follower) continue;
    near.emplace_back(Norm(d), t.id);
  }
  std::sort(near.begin(), near.end());
  std::vector<std::string> ids;
  for (const auto& [d, id] : near) ids.push_back(id);
  return ids;
}

std::vector<std::string> ForecastTracks(const Scenario& scenario, int step,
                                        const ScenarioProblemOptions& options) {
  std::vector<std::string> ids = NearbyAgents(scenario, step, options);
  ids.insert(ids.begin(), EgoId(scenario, options));
  return ids;
}

std::optional<Corridor> RouteCorridor(const LaneGraph& graph, const std::vector<int64_t>& route,
                                      const ScenarioProblemOptions& options) {
  return CorridorFromRoute(graph, route, options.intersection_widening_m, options.crossable_widening_m);
}

std::optional<PlanningProblem> ProblemFromScenario(const Scenario& scenario, int step,
                                                   const JointForecast& forecast,
                                                   const ScenarioProblemOptions& options,
                                                   std::string* why) {
  std::string bad;
  if (!options.IsValid(&bad)) throw ConfigError("scenario problem options", bad);
  if (!scenario.map) throw Error("scenario " + scenario.id + ": no map");
  const std::string ego_id = EgoId(scenario, options);
  const AgentState& ego = EgoStateAt(scenario, step, ego_id);
  auto no_answer = [why](const std::string& msg) {
    if (why) *why = msg;
    return std::nullopt;
  };

  PlanningProblem problem;
  problem.ego.x = ego.x;
  problem.ego.y = ego.y;
  problem.ego.heading = ego.heading;
  problem.ego.v = std::hypot(ego.vx, ego.vy);
  // Acceleration and steering are not recorded: 0 (the planner's jerk and steering-rate
  // limits take it from there).

  const LaneGraph graph(scenario.map);
  const auto lane = graph.NearestLane(ego.position(), options.lane_search_radius_m, ego.heading);
  if (!lane) {
    return no_answer("ego '" + ego_id + "' is not within " +
                     std::to_string(options.lane_search_radius_m) + " m of a lane");
  }
  const std::vector<int64_t> route =
      graph.RouteAlongSuccessors(lane->lane_id, options.route_length_m, lane->s);
  const auto corridor = RouteCorridor(graph, route, options);
  if (!corridor) return no_answer("the lane route from lane " + std::to_string(lane->lane_id) +
                                  " has no usable corridor");
  problem.corridor = *corridor;

  problem.desired_speed_mps = TargetSpeed(options.target_speed_mps, problem.ego.v, graph.Find(lane->lane_id), options);

  problem.forecast = forecast;
  problem.ego_forecast = TakeEgoForecast(&problem.forecast, ego_id);
  return problem;
}

double TargetSpeed(double given_mps, double ego_speed_mps, const LaneSegment* ego_lane,
                   const ScenarioProblemOptions& options, std::string* source) {
  const bool limited = options.use_speed_limits && ego_lane && ego_lane->speed_limit_mps;
  if (source) *source = given_mps >= 0 ? "given" : limited ? "speed limit" : "ego speed";
  if (given_mps >= 0) return given_mps;
  const double floor = limited ? options.min_auto_speed_mps : options.default_speed_mps;
  const double ceiling = limited ? *ego_lane->speed_limit_mps : options.max_auto_speed_mps;
  return std::min(std::max(ego_speed_mps, floor), ceiling);
}

}  // namespace cogdrive::planner
