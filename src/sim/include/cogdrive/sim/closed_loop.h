// cogdrive/sim/closed_loop.h — closed-loop simulation: the other agents replay their logs
// (agents = log) or react to the ego (agents = idm, cogdrive/sim/agents.h), the ego predicts
// from what it has observed, plans, and executes the first step of its plan through a
// kinematic bicycle plant, every 0.1 s.
//
// Frames and units: the scenario's map frame, metres, seconds, radians, m/s. Steps are the
// scenario's time steps (dt = scenario.dt_s, 0.1 s in every dataset we read).
//
// One cycle at step t (start_step <= t < end_step):
//   1. the observed scene: every track's states at steps <= t from the log, the ego's own
//      states from start_step on replaced by the simulated ones; nothing later than t is
//      visible to the predictor (later states are invalid in the copy it reads);
//   2. forecast the ego and the agents near it (planner::ForecastTracks) with the predictor;
//      the single-mode variant keeps only the most probable joint mode (probability 1); the
//      ego's own modes become the planner's nominal (PlanningProblem::ego_forecast);
//   3. plan with the fixed reference route chosen at the start (nearest lane to the ego with
//      its heading, then successors — at forks those the logged ego took, its mission, or the
//      straightest (route_source) —, route_length_m; or the lanes given in `route`); the
//      logged trajectory itself is never used;
//   4. apply the plan's first input (jerk, steering rate) to the plant for one step; the
//      plant clamps to its own limits (plant_limits), so a planner bug cannot make the ego
//      do the impossible;
//   5. the agents advance to t + 1: their logged states (log), or their reaction to the
//      ego's state at t (idm, or SUMO itself on generated scenes: sumo, with the ego put
//      into SUMO at its pose at t + 1 before SUMO's step).
// The run ends at end_step = min(start_step + duration, last step of the log).
//
// Example:
//   sim::SimOptions opt;                           // ego = scenario's ego (else focal), 4.0 s
//   auto predictor = predict::MakePredictor("lane-following");
//   sim::SimRun run = sim::RunClosedLoop(scenario, *predictor, opt);
//   sim::RunMetrics m = sim::ComputeMetrics(run, opt.metrics);
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "cogdrive/core/fields.h"
#include "cogdrive/core/forecast.h"
#include "cogdrive/core/scenario.h"
#include "cogdrive/planner/planner.h"
#include "cogdrive/planner/scenario_problem.h"
#include "cogdrive/predict/predictor.h"
#include "cogdrive/sim/agents.h"

namespace cogdrive::sim {

enum class PlannerVariant {
  kTree,        // the CogDrive tree over every kept mode
  kSingleMode,  // the same planner against the most probable joint mode only
};
const char* ToString(PlannerVariant variant);  // "tree", "single-mode"
// "tree" | "single-mode"; throws ConfigError naming `field` otherwise.
PlannerVariant ParsePlannerVariant(const std::string& name, const std::string& field = "--planner");

// QP iterations per cycle (planner::PlannerOptions::work_budget_qp_iterations) for sim.
constexpr int kDefaultWorkBudget = 200;
// "work: 400 QP iterations", "wall: 80 ms", or both joined by " + ".
std::string BudgetDescription(const planner::PlannerOptions& options);

enum class RouteSource { kLog, kMap };
// "log" | "map"; throws ConfigError naming `field` otherwise.
RouteSource ParseRouteSource(const std::string& name, const std::string& field = "--route-source");

struct SimOptions : Fields<SimOptions> {
  std::string ego_id;           // empty: the scenario's ego track, else its focal track
  double start_s = 4.0;         // ego control starts at this time from the log's first step
  double duration_s = 6.0;      // closed-loop length (clipped to the end of the log)
  double target_speed_mps = -1; // < 0: planner::TargetSpeed (the ego's logged speed at
                                // the start, clamped to [3, the start lane's speed limit or 15])
  std::vector<int64_t> route;   // lane ids of the reference route; empty: chosen at the start
  // How the route is chosen when `route` is empty: kLog, the mission route of the logged ego
  // (from its nearest lane, at every fork the successor its logged path takes, as nuPlan
  // hands its planners the expert's route; only lane ids, never its trajectory), else kMap,
  // the straightest successors. kLog falls back to kMap when the ego has no logged future.
  RouteSource route_source = RouteSource::kLog;
  // true: the ego starts at the acceleration its logged speeds show (the least-squares slope
  // of the last 0.5 s, m/s^2, clamped to plant_limits), as nuPlan starts from the log's
  // dynamic state; false: at 0. Off: measured twice
  // (2026-12-18, 2026-12-24), worse on more columns than better (docs/PLANNER.md *The ego
  // starts at its logged acceleration*).
  bool start_at_logged_acceleration = false;
  // true: the ego starts at the steering its logged headings show: the curvature of the
  // least-squares heading rate over the last 0.5 s divided by the speed, atan(curvature *
  // wheelbase), clamped to the plant's steering bound at that speed (0 below 1 m/s, where the
  // heading rate says little about the path). An ego handed over in a bend keeps turning
  // instead of starting straight and catching up at the steering-rate limit (0.5 rad/s).
  // false: at 0 (docs/PLANNER.md *The ego starts at its logged steering*).
  bool start_at_logged_steering = false;
  // Standstill hold, m/s (0: off): below this speed, when the executed plan stands (its speed
  // below the planner's responsibility.stopped_speed_mps for the next 0.5 s), the plant's
  // brakes bring the car to rest within the step (v = 0, a = 0), as a vehicle's standstill
  // management does. Without it a plant a few cm/s faster than a plan that came to rest
  // follows that plan's eased-off braking and creeps on at that speed, into a contact the
  // metric then blames on a moving ego (docs/PLANNER.md *A standstill hold, and the stall
  // retry with it*). 0.1 since 2026-12-25 16:40.
  double standstill_hold_mps = 0.1;
  // true: the planner's forecast keeps parked cars standing (predict/parked.h: a car that
  // stood through its observed history beside the lanes; every mode of it becomes its pose),
  // whatever the predictor. The default since 2026-12-25 (docs/PLANNER.md *Parked cars stay
  // parked*): a learned model gives parked cars pull-out modes that held the tree behind them.
  bool keep_parked = true;
  // The scene adapter's options, as `plan` uses them (planner/scenario_problem.h): the ego's
  // lane search, the route's length (the sim's default 250 m: a 6 s run at up to 15 m/s stays
  // on it with a 5 s horizon ahead), junction widening, the agents forecast (radius,
  // followers). Its ego_id and target speed come from the fields above and below per run.
  planner::ScenarioProblemOptions scene = [] {
    planner::ScenarioProblemOptions o;
    o.route_length_m = 250.0;
    return o;
  }();
  PlannerVariant variant = PlannerVariant::kTree;
  AgentPolicy agents = AgentPolicy::kLog;  // the other agents: log replay or reactive (agents.h)
  IdmOptions idm;                           // the reactive agents' model
  SumoOptions sumo;                         // agents = sumo: the co-simulation (sumo_agents.h)
  // horizon_steps, limits, weights, ...; the sim's default caps acceleration at 2.0 m/s^2
  // (inside nuPlan's 2.4 comfort bound; the planner's own default is 2.5).
  // The budget is deterministic (work_budget_qp_iterations, no wall clock), so a run gives
  // the same metrics on any machine at any load; set planner.time_budget_s for a wall-clock
  // guard as deployed.
  planner::PlannerOptions planner = [] {
    planner::PlannerOptions o;
    o.limits.max_acceleration = 2.0;
    o.time_budget_s = 0.0;
    o.work_budget_qp_iterations = kDefaultWorkBudget;
    return o;
  }();
  planner::VehicleLimits plant_limits;  // the plant's own limits (default: the planner's)
  // Keep every cycle's forecast and plan tree in the run (pictures, animations); batch
  // benchmarks turn it off to save memory.
  bool keep_cycle_details = true;

  // False with *why naming the field when an option is out of range.
  bool IsValid(std::string* why) const;

  // What a config file sets here (core/fields.h; batch.h ApplyConfigFile): the run's span
  // and the scene adapter's options ("scene.*"); the planner's and the IDM agents' have
  // their own lists (PlannerOptions, IdmOptions).
  template <class Self, class F>
  static void VisitFields(Self& o, F& f) {
    f("start_s", o.start_s);
    f("duration_s", o.duration_s);
    f("start_at_logged_acceleration", o.start_at_logged_acceleration);
    f("start_at_logged_steering", o.start_at_logged_steering);
    f("standstill_hold_mps", o.standstill_hold_mps);
    f("keep_parked", o.keep_parked);
    VisitNested("scene", o.scene, f);
  }
};

// The simulated ego at one step (box centre, as the planner's state).
struct EgoSample {
  int step = 0;
  double t_s = 0.0;   // seconds since the log's first step
  double x = 0, y = 0, heading = 0, v = 0;
  double acceleration = 0, steering = 0;   // plant state (m/s^2, rad)
  double jerk = 0, steering_rate = 0;      // input applied from this step to the next
  double yaw_rate = 0;                     // v tan(steering) / wheelbase, rad/s
};

struct CycleRecord {
  int step = 0;
  planner::PlanStatus status = planner::PlanStatus::kConverged;
  planner::FallbackKind fallback = planner::FallbackKind::kNone;
  bool verified_safe = false;
  int num_agents = 0;       // agents forecast
  int num_modes = 0;        // modes in the forecast the planner saw
  int branches = 0;
  double predict_s = 0, plan_s = 0, cycle_s = 0;  // wall time
  // Inside plan_s (planner::PlanSummary): QP solves, model building, checks; iterations.
  double qp_s = 0, setup_s = 0, check_s = 0;
  int sqp_iterations = 0, qp_iterations = 0;
  int qp_rows = 0;  // soft rows of the cycle's largest QP (PlanSummary::qp_rows)
  bool warm_started = false;
  bool budget_exhausted = false;  // the SQP stopped at the budget (PlanSummary)
  bool sharp_retry = false;       // solved again with weights.jerk (PlanSummary)
  bool planned_stop = false;      // the plan is the last-resort stop (PlanSummary)
  planner::Blocker blocker;  // what blocked the plan (fallback cycles)
  planner::Blocker limiter;  // what held the returned plan (PlanSummary::limiter)
  std::vector<std::string> parked;  // tracks the forecast kept standing (SimOptions::keep_parked)
  // Only with keep_cycle_details:
  JointForecast forecast;   // what the planner saw (single-mode: one mode)
  planner::TrajectoryTree tree;
  planner::TrajectoryTree initial_guess;  // the SQP's start (Planner::last_initial_guess)
  planner::Trajectory execute;
};

struct SimRun {
  std::string scenario_id, ego_id, predictor, variant;
  // Not empty: the run has no reference and was not driven; why (the ego not within
  // scene.lane_search_radius_m of a lane at the start, or a route without a usable
  // corridor). Such a run has the start sample only and no cycles: a result, not an error.
  std::string no_reference;
  int start_step = 0, end_step = 0;
  double dt_s = 0.1;
  double target_speed_mps = 0;
  std::string target_speed_source;  // "given", "speed limit" or "ego speed" (planner::TargetSpeed)
  std::vector<int64_t> route;
  std::string route_source;        // "log", "map" or "given"
  planner::Corridor corridor;      // the reference route's corridor (fixed for the run)
  planner::EgoGeometry geometry;   // the ego's box
  std::string budget;              // the planner's budget, e.g. "work: 400 QP iterations"
  std::vector<EgoSample> ego;      // steps start_step .. end_step (inclusive)
  std::vector<CycleRecord> cycles; // one per step start_step .. end_step - 1
  AgentsSummary agents;            // the agent policy, reactive and replayed agents
  // The log with the ego's track replaced by the simulated states from start_step to
  // end_step (invalid after end_step), ego_track_id set to the ego (and focal_track_id
  // cleared when the ego was the focal), and with reactive agents their simulated states
  // (invalid after end_step): what metrics and pictures read.
  Scenario scene;
  Track logged_ego;  // the ego's track as logged (progress against the log)
};

// Runs one closed-loop simulation. No lane near the ego or no usable corridor is a result:
// the run comes back undriven with SimRun::no_reference saying why. Throws ConfigError for
// invalid options, cogdrive::Error naming the scene when the input cannot be simulated (no
// map, the ego missing or invalid at the start, the start outside the log, a predictor
// failure; with sumo: not a generated scene, its simulation not rebuilt, SUMO failing —
// sumo_agents.h).
SimRun RunClosedLoop(const Scenario& scenario, predict::Predictor& predictor,
                     const SimOptions& options);

// The ego track's id under options (options.ego_id, else the ego, else the focal track).
std::string SimEgoId(const Scenario& scenario, const SimOptions& options);

}  // namespace cogdrive::sim
