#include "cogdrive/sim/closed_loop.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>

#include "cogdrive/core/error.h"
#include "cogdrive/map/lane_graph.h"
#include "cogdrive/planner/vehicle.h"
#include "cogdrive/predict/parked.h"
#include "cogdrive/sim/metrics.h"  // EgoBox

namespace cogdrive::sim {

namespace {

using Clock = std::chrono::steady_clock;
double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

// The most probable mode alone, with probability 1: each agent's own most probable mode
// where the forecast has per-agent probabilities, else the most probable joint mode.
JointForecast MostLikelyMode(const JointForecast& f) {
  if (f.NumModes() <= 1) return f;
  auto argmax = [](const std::vector<double>& p) {
    return static_cast<int>(std::max_element(p.begin(), p.end()) - p.begin());
  };
  JointForecast one = f;
  one.mode_probabilities = {1.0};
  for (auto& a : one.agents) {
    a.modes = {a.modes[argmax(a.Probabilities(f.mode_probabilities))]};
    a.mode_probabilities.clear();
  }
  return one;
}

// The plant: the kinematic bicycle of planner/vehicle.h integrated with two half steps
// (not the planner's one Euler step, so plan and plant differ slightly, as on a vehicle),
// inputs and states clamped to the plant's own limits.
EgoSample PlantStep(const EgoSample& s, double jerk, double steering_rate, double dt,
                    const planner::VehicleLimits& lim, const planner::EgoGeometry& geo) {
  const double j = std::clamp(jerk, -lim.max_jerk, lim.max_jerk);
  const double sr = std::clamp(steering_rate, -lim.max_steering_rate, lim.max_steering_rate);
  EgoSample n = s;
  const double h = 0.5 * dt;
  for (int sub = 0; sub < 2; ++sub) {
    n.x += h * n.v * std::cos(n.heading);
    n.y += h * n.v * std::sin(n.heading);
    n.heading = WrapAngle(n.heading + h * n.v * std::tan(n.steering) / geo.wheelbase_m);
    n.v = std::clamp(n.v + h * n.acceleration, 0.0, lim.max_speed_mps);
    n.acceleration = std::clamp(n.acceleration + h * j, -lim.max_deceleration, lim.max_acceleration);
    const double steer_max = planner::SteeringBoundAt(lim, geo, n.v, n.steering, h);  // at the new speed
    n.steering = std::clamp(n.steering + h * sr, -steer_max, steer_max);
    // At rest the brakes hold the car: no negative acceleration accumulates.
    if (n.v <= 0.0 && n.acceleration < 0.0) n.acceleration = 0.0;
  }
  n.step = s.step + 1;
  n.t_s = s.t_s + dt;
  n.jerk = n.steering_rate = 0.0;
  n.yaw_rate = n.v * std::tan(n.steering) / geo.wheelbase_m;
  return n;
}

AgentState AsAgentState(const EgoSample& e) {
  AgentState a;
  a.valid = true;
  a.x = e.x;
  a.y = e.y;
  a.heading = e.heading;
  a.vx = e.v * std::cos(e.heading);
  a.vy = e.v * std::sin(e.heading);
  return a;
}

}  // namespace

std::string BudgetDescription(const planner::PlannerOptions& o) {
  std::string out;
  if (o.work_budget_qp_iterations > 0) {
    out = "work: " + std::to_string(o.work_budget_qp_iterations) + " QP iterations";
    if (o.work_budget_evaluation_weight > 0) {
      char w[64];
      std::snprintf(w, sizeof w, ", a model build counting %g", o.work_budget_evaluation_weight);
      out += w;
    }
  }
  if (o.time_budget_s > 0) {
    if (!out.empty()) out += " + ";
    out += "wall: " + std::to_string(static_cast<int>(std::lround(1e3 * o.time_budget_s))) + " ms";
  }
  return out.empty() ? "none" : out;
}

RouteSource ParseRouteSource(const std::string& name, const std::string& field) {
  if (name == "log") return RouteSource::kLog;
  if (name == "map") return RouteSource::kMap;
  throw ConfigError(field, "expected 'log' or 'map', got '" + name + "'");
}

const char* ToString(PlannerVariant variant) {
  return variant == PlannerVariant::kTree ? "tree" : "single-mode";
}

PlannerVariant ParsePlannerVariant(const std::string& name, const std::string& field) {
  if (name == "tree") return PlannerVariant::kTree;
  if (name == "single-mode") return PlannerVariant::kSingleMode;
  throw ConfigError(field, "expected 'tree' or 'single-mode', got '" + name + "'");
}

bool SimOptions::IsValid(std::string* why) const {
  auto fail = [why](const std::string& msg) {
    if (why) *why = msg;
    return false;
  };
  if (!(start_s >= 0) || !std::isfinite(start_s)) return fail("start_s: expected a finite value >= 0");
  if (!(duration_s > 0) || !std::isfinite(duration_s)) return fail("duration_s: expected a finite value > 0");
  if (!std::isfinite(target_speed_mps)) return fail("target_speed_mps: expected a finite value");
  if (!(standstill_hold_mps >= 0) || !std::isfinite(standstill_hold_mps))
    return fail("standstill_hold_mps: expected a finite value >= 0 (0: off)");
  std::string inner;
  if (!scene.IsValid(&inner)) return fail("scene." + inner);
  if (!planner.IsValid(&inner)) return fail("planner." + inner);
  if (!plant_limits.IsValid(&inner)) return fail("plant_limits." + inner);
  if (!idm.IsValid(&inner)) return fail("idm." + inner);
  if (!sumo.IsValid(&inner)) return fail("sumo." + inner);
  return true;
}

std::string SimEgoId(const Scenario& s, const SimOptions& o) {
  if (!o.ego_id.empty()) return o.ego_id;
  return s.ego_track_id.empty() ? s.focal_track_id : s.ego_track_id;
}

namespace {

// The run's steps: start_step .. end_step, checked against the scene (throws Error naming it).
struct RunSpan {
  const Track* ego_track = nullptr;
  int start = 0, end = 0;
};
RunSpan CheckedSpan(const Scenario& scenario, const std::string& ego_id, const SimOptions& options) {
  const std::string& id = scenario.id;
  if (!scenario.map) throw Error("scene " + id + ": no map, cannot choose a reference route");
  RunSpan span;
  span.ego_track = scenario.FindTrack(ego_id);
  if (!span.ego_track) throw Error("scene " + id + ": no ego track '" + ego_id + "' (give --ego)");
  const double dt = scenario.dt_s;
  span.start = static_cast<int>(std::lround(options.start_s / dt));
  if (span.start >= scenario.num_timesteps - 1)
    throw Error("scene " + id + ": start " + std::to_string(options.start_s) + " s is at or beyond the log's last step (" +
                std::to_string((scenario.num_timesteps - 1) * dt) + " s)");
  if (!span.ego_track->states[span.start].valid)
    throw Error("scene " + id + ": ego '" + ego_id + "' is not valid at the start step " + std::to_string(span.start));
  span.end = std::min(scenario.num_timesteps - 1, span.start + static_cast<int>(std::lround(options.duration_s / dt)));
  return span;
}

// The least-squares slope (per second) of value(state) over the valid samples of the last
// 0.5 s of `track` up to `step` (at least 3, consecutive up to step; in closed form, exact for
// a constant value); NaN with fewer. `value` is called on the samples from `step` back.
template <class Value>
double LoggedSlope(const Track& track, int step, double dt, Value value) {
  constexpr int kSamples = 6;  // 0.5 s at 10 Hz
  double sum_t = 0, sum_v = 0, sum_tt = 0, sum_tv = 0;
  int n = 0;
  for (int k = step; k >= 0 && k > step - kSamples && track.states[k].valid; --k) {
    const double t = (k - step) * dt, v = value(track.states[k]);
    sum_t += t;
    sum_v += v;
    sum_tt += t * t;
    sum_tv += t * v;
    ++n;
  }
  if (n < 3) return std::nan("");
  return (n * sum_tv - sum_t * sum_v) / (n * sum_tt - sum_t * sum_t);
}

// The ego's acceleration at `step` from its logged speeds (m/s^2): their least-squares slope
// (LoggedSlope), clamped to the plant's limits, and never negative at rest (the plant's
// brakes hold the car); 0 where the log has too few. Logs record velocity, not acceleration.
double LoggedAcceleration(const Track& track, int step, double dt, const planner::VehicleLimits& lim) {
  const double slope =
      LoggedSlope(track, step, dt, [](const AgentState& s) { return std::hypot(s.vx, s.vy); });
  const double v_now = std::hypot(track.states[step].vx, track.states[step].vy);
  if (!std::isfinite(slope) || (v_now <= 0.0 && slope < 0.0)) return 0.0;
  return std::clamp(slope, -lim.max_deceleration, lim.max_acceleration);
}

// The ego's steering at `step` from its logged headings (rad): the least-squares slope of the
// unwrapped heading (LoggedSlope) is the yaw rate; over the logged speed it is the path's
// curvature, and the bicycle's steering for it atan(curvature * wheelbase), clamped to the
// plant's bound at that speed. 0 below 1 m/s (a heading rate there says little about the
// path) or with too few samples.
double LoggedSteering(const Track& track, int step, double dt, const planner::VehicleLimits& lim,
                      const planner::EgoGeometry& geo) {
  constexpr double kMinSpeed = 1.0;
  const double v_now = std::hypot(track.states[step].vx, track.states[step].vy);
  if (!(v_now >= kMinSpeed)) return 0.0;
  // Unwrapped from `step` back: each heading within pi of the one after it.
  double after = track.states[step].heading;
  const double yaw_rate = LoggedSlope(track, step, dt, [&after](const AgentState& s) {
    return after += WrapAngle(s.heading - after);
  });
  if (!std::isfinite(yaw_rate)) return 0.0;
  const double bound = planner::SteeringBoundAt(lim, geo, v_now);
  return std::clamp(std::atan(yaw_rate / v_now * geo.wheelbase_m), -bound, bound);
}

// The standstill hold's look-ahead: the plan stands when it stays below the stopped speed
// over this long (a pull-away from rest, its acceleration ramping up from 0, reaches it well
// within: at 0.4 m/s^3 of jerk, already).
constexpr double kStandstillLookS = 0.5;

// True when every point of `plan` from its second up to look_s stays below stopped_mps.
bool PlanStands(const planner::Trajectory& plan, double look_s, double stopped_mps) {
  if (plan.size() < 2) return false;
  for (size_t i = 1; i < plan.size() && plan[i].t - plan[0].t <= look_s + 1e-9; ++i)
    if (!(plan[i].v < stopped_mps)) return false;
  return true;
}

// The reference route and its corridor, fixed for the run (into run.route, route_source,
// corridor); when there is none, why (and run->no_reference).
bool ChooseRoute(const LaneGraph& graph, const RunSpan& span, const SimOptions& options, SimRun* run) {
  const AgentState& s0 = span.ego_track->states[span.start];
  run->route = options.route;
  if (run->route.empty()) {
    Polyline logged_path;
    if (options.route_source == RouteSource::kLog)
      for (int k = span.start; k < static_cast<int>(span.ego_track->states.size()); ++k)
        if (span.ego_track->states[k].valid) logged_path.push_back(span.ego_track->states[k].position());
    // Where junction connectors overlap, the lane the logged path takes (LaneGraph::LaneAlongPath).
    const double radius = options.scene.lane_search_radius_m;
    auto lane = graph.LaneAlongPath(s0.position(), radius, s0.heading, logged_path);
    if (!lane) lane = graph.NearestLane(s0.position(), radius, s0.heading);
    if (!lane) {
      char buf[160];
      std::snprintf(buf, sizeof(buf), "ego '%s' is not within %.1f m (scene.lane_search_radius_m) of a lane at the start",
                    run->ego_id.c_str(), radius);
      run->no_reference = buf;
      return false;
    }
    const double length = options.scene.route_length_m;
    run->route = logged_path.size() >= 2 ? graph.RouteAlongPath(lane->lane_id, logged_path, length, lane->s)
                                         : graph.RouteAlongSuccessors(lane->lane_id, length, lane->s);
    run->route_source = logged_path.size() >= 2 ? "log" : "map";
  } else {
    run->route_source = "given";
  }
  const auto corridor = planner::RouteCorridor(graph, run->route, options.scene);
  if (!corridor) {
    run->no_reference = "the reference route has no usable corridor (lanes missing from the map?)";
    return false;
  }
  run->corridor = *corridor;
  return true;
}

// The scene the predictor observes: nothing after the start step, the ego's box the planner's.
Scenario ObservedAtStart(const Scenario& scenario, const SimRun& run, const EgoSample& ego, Track** observed_ego) {
  Scenario observed = scenario;
  for (Track& t : observed.tracks) {
    for (int k = run.start_step + 1; k < static_cast<int>(t.states.size()); ++k) t.states[k].valid = false;
    if (t.id == run.ego_id) *observed_ego = &t;
  }
  (*observed_ego)->length_m = run.geometry.length_m;
  (*observed_ego)->width_m = run.geometry.width_m;
  (*observed_ego)->states[run.start_step] = AsAgentState(ego);
  return observed;
}

// One cycle's forecast and plan at step t (the cycle's timings, counts and, with
// keep_cycle_details, its forecast and tree recorded in *cycle).
planner::PlanSummary PlanCycle(const Scenario& observed, int t, const EgoSample& ego, const SimRun& run,
                               predict::Predictor& predictor, planner::Planner& planner,
                               const planner::ScenarioProblemOptions& nearby, const SimOptions& options,
                               const LaneGraph& graph, CycleRecord* cycle) {
  const auto c0 = Clock::now();
  cycle->step = t;
  predict::PredictionRequest request;
  request.scenario = &observed;
  request.current_step = t;
  request.track_ids = planner::ForecastTracks(observed, t, nearby);
  request.horizon_steps = options.planner.horizon_steps;
  request.ego_id = run.ego_id;
  request.horizon_steps = predict::ClampHorizon(predictor, request.horizon_steps);
  JointForecast forecast;
  forecast.dt_s = run.dt_s;
  forecast.origin_step = t;
  if (!request.track_ids.empty()) {
    try {
      forecast = predictor.Predict(request);
    } catch (const Error& e) {
      throw Error("scene " + run.scenario_id + " step " + std::to_string(t) + ": predictor " + predictor.Name() +
                  " failed: " + e.what());
    }
    if (options.keep_parked) cycle->parked = predict::KeepParked(request, {}, graph, &forecast);
  }
  if (options.variant == PlannerVariant::kSingleMode) forecast = MostLikelyMode(forecast);
  planner::EgoForecast ego_forecast = planner::TakeEgoForecast(&forecast, run.ego_id);
  const auto c1 = Clock::now();

  planner::PlanningProblem problem;
  problem.ego = {ego.x, ego.y, ego.v, ego.heading, ego.acceleration, ego.steering};
  problem.corridor = run.corridor;
  problem.desired_speed_mps = run.target_speed_mps;
  problem.forecast = std::move(forecast);  // back below when the cycle keeps it
  problem.ego_forecast = std::move(ego_forecast);
  planner::PlanSummary plan = planner.Plan(problem);
  const auto c2 = Clock::now();
  COGDRIVE_CHECK(plan.execute.size() >= 2, "planner returned fewer than 2 points");

  cycle->status = plan.status;
  cycle->fallback = plan.fallback;
  cycle->verified_safe = plan.verified_safe;
  cycle->num_agents = static_cast<int>(problem.forecast.agents.size());
  cycle->num_modes = problem.forecast.NumModes();
  cycle->branches = static_cast<int>(plan.tree.branches.size());
  cycle->qp_s = plan.qp_time_s;
  cycle->setup_s = plan.setup_time_s;
  cycle->check_s = plan.check_time_s;
  cycle->sqp_iterations = plan.sqp_iterations;
  cycle->qp_iterations = plan.qp_iterations;
  cycle->qp_rows = plan.qp_rows;
  cycle->warm_started = plan.warm_started;
  cycle->budget_exhausted = plan.budget_exhausted;
  cycle->sharp_retry = plan.sharp_retry;
  cycle->planned_stop = plan.planned_stop;
  cycle->blocker = plan.blocker;
  cycle->limiter = plan.limiter;
  cycle->predict_s = Seconds(c0, c1);
  cycle->plan_s = Seconds(c1, c2);
  if (options.keep_cycle_details) {
    cycle->forecast = std::move(problem.forecast);
    cycle->tree = plan.tree;
    cycle->initial_guess = planner.last_initial_guess();
    cycle->execute = plan.execute;
  }
  return plan;
}

// The scene metrics and pictures read: the log with the simulated ego and, with reactive
// agents, their simulated states (invalid after end_step).
void FinalScene(const Scenario& scenario, const Scenario& observed, const SimOptions& options, SimRun* run) {
  run->scene = scenario;
  run->scene.ego_track_id = run->ego_id;  // drawn and labelled as the ego (green "AV")
  if (run->scene.focal_track_id == run->ego_id) run->scene.focal_track_id.clear();
  for (size_t k = 0; k < run->scene.tracks.size(); ++k) {
    Track& t = run->scene.tracks[k];
    if (t.id == run->ego_id) {
      t.length_m = run->geometry.length_m;
      t.width_m = run->geometry.width_m;
      for (int s = run->start_step; s < static_cast<int>(t.states.size()); ++s) t.states[s].valid = false;
      for (const EgoSample& e : run->ego) t.states[e.step] = AsAgentState(e);
    } else if (options.agents != AgentPolicy::kLog) {
      for (int s = run->start_step; s < static_cast<int>(t.states.size()); ++s)
        t.states[s] = s <= run->end_step ? observed.tracks[k].states[s] : AgentState{};
    }
  }
}

EgoView ViewOf(const EgoSample& e, const planner::EgoGeometry& geometry) {
  return {EgoBox(e, geometry), e.v * std::cos(e.heading), e.v * std::sin(e.heading)};
}

}  // namespace

SimRun RunClosedLoop(const Scenario& scenario, predict::Predictor& predictor, const SimOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw ConfigError("sim options", why);
  const std::string ego_id = SimEgoId(scenario, options);
  const RunSpan span = CheckedSpan(scenario, ego_id, options);
  const double dt = scenario.dt_s;

  SimRun run;
  run.scenario_id = scenario.id;
  run.ego_id = ego_id;
  run.predictor = predictor.Name();
  run.variant = ToString(options.variant);
  run.start_step = span.start;
  run.end_step = span.end;
  run.dt_s = dt;
  run.geometry = options.planner.geometry;
  run.budget = BudgetDescription(options.planner);

  // Initial ego state from the log: pose, speed and (start_at_logged_acceleration) the
  // acceleration its speeds show (LoggedAcceleration), (start_at_logged_steering) the
  // steering its headings show (LoggedSteering); neither is recorded, each 0 when off.
  const AgentState& s0 = span.ego_track->states[span.start];
  EgoSample ego;
  ego.step = span.start;
  ego.t_s = span.start * dt;
  ego.x = s0.x;
  ego.y = s0.y;
  ego.heading = s0.heading;
  ego.v = std::min(std::hypot(s0.vx, s0.vy), options.plant_limits.max_speed_mps);
  if (options.start_at_logged_acceleration)
    ego.acceleration = LoggedAcceleration(*span.ego_track, span.start, dt, options.plant_limits);
  if (options.start_at_logged_steering) {
    ego.steering = LoggedSteering(*span.ego_track, span.start, dt, options.plant_limits, run.geometry);
    ego.yaw_rate = ego.v * std::tan(ego.steering) / run.geometry.wheelbase_m;
  }
  const LaneGraph graph(scenario.map);
  const bool routed = ChooseRoute(graph, span, options, &run);
  run.target_speed_mps =
      planner::TargetSpeed(options.target_speed_mps, ego.v, routed && !run.route.empty() ? graph.Find(run.route.front()) : nullptr,
                           options.scene, &run.target_speed_source);
  if (!routed) {
    run.ego.push_back(ego);
    run.agents.policy = ToString(options.agents);
    run.logged_ego = *span.ego_track;
    run.scene.id = scenario.id;
    run.scene.source = scenario.source;
    run.scene.tags = scenario.tags;
    return run;
  }
  Track* observed_ego = nullptr;
  Scenario observed = ObservedAtStart(scenario, run, ego, &observed_ego);

  planner::ScenarioProblemOptions nearby = options.scene;
  nearby.ego_id = ego_id;
  nearby.target_speed_mps = run.target_speed_mps;
  nearby.ego_length_m = run.geometry.length_m;

  planner::Planner planner(options.planner);
  Agents agents(scenario, ego_id, span.start, options.agents, options.idm, &graph, options.sumo);
  run.ego.push_back(ego);
  for (int t = span.start; t < span.end; ++t) {
    const auto c0 = Clock::now();
    observed.num_observed = t + 1;
    CycleRecord cycle;
    const planner::PlanSummary plan = PlanCycle(observed, t, ego, run, predictor, planner, nearby, options, graph, &cycle);
    // Execute the first input through the plant. The longitudinal input takes the plant to
    // the plan's acceleration at the next step: the plan's own first jerk when the plan starts
    // from the plant's acceleration (every solved plan), and an ease towards the plan when a
    // fallback continues a previous plan from where the plant now is (replaying that plan's
    // jerks instead, a braking plan's ease-off at rest, after the plant had stopped a step
    // earlier than the plan, rolled the car forward into a vehicle; docs/SIM.md).
    const double jerk = plan.execute.size() > 1
                            ? (plan.execute[1].acceleration - run.ego.back().acceleration) / dt
                            : plan.execute[0].jerk;
    run.ego.back().jerk = jerk;
    run.ego.back().steering_rate = plan.execute[0].steering_rate;
    ego = PlantStep(run.ego.back(), jerk, plan.execute[0].steering_rate, dt, options.plant_limits, run.geometry);
    if (options.standstill_hold_mps > 0 && run.ego.back().v < options.standstill_hold_mps &&
        PlanStands(plan.execute, kStandstillLookS, options.planner.responsibility.stopped_speed_mps)) {
      ego.v = 0.0;  // the brakes hold it: at rest within the step (the position moved < hold * dt)
      ego.acceleration = 0.0;
      ego.yaw_rate = 0.0;
    }
    run.ego.push_back(ego);
    // The agents advance (log or reaction to the ego at t), the ego from the plant.
    const EgoView before = ViewOf(run.ego[run.ego.size() - 2], run.geometry), after = ViewOf(ego, run.geometry);
    agents.Step(t, &before, &observed, &after);
    observed_ego->states[t + 1] = AsAgentState(ego);
    cycle.cycle_s = Seconds(c0, Clock::now());
    run.cycles.push_back(std::move(cycle));
  }
  run.agents = agents.summary();
  run.logged_ego = *span.ego_track;
  FinalScene(scenario, observed, options, &run);
  return run;
}

}  // namespace cogdrive::sim
