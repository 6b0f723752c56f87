// cogdrive/sim/metrics.h — safety, progress and comfort metrics of a closed-loop run, and
// their aggregate over many runs (terminal table, JSON, CSV).
//
// Frames and units: map frame, metres, seconds, m/s, m/s^2, m/s^3, rad/s.
//
// Definitions (per run, over the simulated steps start_step .. end_step):
//   collision        the ego's oriented box (planner geometry) overlaps an agent's logged box
//                    (core AgentBoxSize) at a step; each agent counts once, at its first
//                    contact (overlaps already present at the start step are listed as
//                    initial_overlaps instead, and an agent whose track begins inside the
//                    ego's box later on as appeared_overlaps: the log, not the planner, put
//                    them there). At fault unless the ego was stopped (v < 0.05 m/s) or the agent
//                    came from behind (its centre behind the ego's rear quarter point,
//                    x_ego_frame < -L/4, and it was moving); hitting a stationary agent
//                    (v < 0.5 m/s) or one ahead is at fault; a lateral contact (the agent
//                    beside the ego, moving) only when the ego straddles lanes side by side
//                    or has a corner off the drivable surface (nuPlan's classes and its
//                    lateral rule; front / lateral by the agent's centre, simplified).
//                    A contact with a standing replayed agent whose box the logged ego's box
//                    overlaps within 1 s (log_overlap) is not at fault: the log drives
//                    through that box too, so the boxes, not the driving, make it (another
//                    driver's seat passing a detection that slides into the lane).
//                    With reactive agents (SimOptions::agents = idm or sumo), a "rear" or
//                    "stopped_ego" contact by a reactive agent is that agent model's fault:
//                    agent_fault = true, counted in agent_fault_collisions, so a defect in
//                    the agent model shows up instead of hiding.
//   min_distance_m   smallest gap between the ego's box and any agent's box (0 on overlap).
//   min_ttc_s        time-to-collision: at each step with the ego moving, ego and agents are
//                    extrapolated at constant velocity (ego along its heading) in steps of
//                    ttc_step_s up to ttc_horizon_s; the first time boxes overlap (agents
//                    already overlapping are excluded: that is a collision). Minimum over the
//                    run; +inf when never within the horizon.
//   progress_m       arc length gained along the reference route (projection of the box
//                    centre, tracked from sample to sample so loops are not short-cut); logged_progress_m the same for the logged ego (when it is valid
//                    at both ends) and progress_ratio = progress / logged progress.
//   off_drivable_s   time with a corner of the ego's box outside the drivable surface
//                    (the union of drivable-area polygons and lane polygons),
//                    corners allowed off_drivable_tolerance_m outside.
//   comfort          as nuPlan's metrics extract it (state_extractors.py): the ego
//                    state's longitudinal and lateral acceleration (the plant's a, and
//                    v * yaw_rate) and its magnitude smoothed by Savitzky-Golay (order 2,
//                    window 8); longitudinal jerk and the jerk of the magnitude, derivatives
//                    of those (order 2, window 15); yaw rate and yaw acceleration,
//                    derivatives of the unwrapped heading (window 5, order 2 and 3); against
//                    nuPlan's ego_is_comfortable thresholds (ComfortThresholds);
//                    comfortable = all within. (Before 2026-12-23: derivatives of the speed
//                    samples over 15, which overshoot at a run's ends.)
//   latency          planner and predictor wall time per cycle: p50, p90, p99, max.
#pragma once

#include <array>
#include <iosfwd>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "cogdrive/core/box.h"  // OrientedBox, BoxesOverlap, BoxDistance
#include "cogdrive/core/geometry.h"
#include "cogdrive/sim/closed_loop.h"

namespace cogdrive::sim {

// The boxes metrics and pictures test: the simulated ego (planner geometry) and an agent's
// logged state (core AgentBoxSize).
OrientedBox EgoBox(const EgoSample& ego, const planner::EgoGeometry& geometry);
OrientedBox AgentBox(const Track& track, const AgentState& state);

// nuPlan's comfort thresholds (nuplan-devkit ego_is_comfortable).
struct ComfortThresholds {
  double min_lon_accel = -4.05;  // m/s^2
  double max_lon_accel = 2.40;
  double max_abs_lat_accel = 4.89;
  double max_abs_yaw_rate = 0.95;   // rad/s
  double max_abs_yaw_accel = 1.93;  // rad/s^2
  double max_abs_lon_jerk = 4.13;   // m/s^3
  double max_abs_jerk = 8.37;       // magnitude of the jerk vector, m/s^3
};

struct MetricsOptions {
  ComfortThresholds comfort;
  double ttc_horizon_s = 3.0;
  double ttc_step_s = 0.1;
  double ttc_threshold_s = 0.95;      // nuPlan's least acceptable TTC
  double off_drivable_tolerance_m = 0.3;
  double stopped_speed_mps = 0.05;    // ego below this: not at fault
  double stationary_speed_mps = 0.5;  // agent below this: stationary
  // The logged ego's comfort (RunMetrics::logged_comfortable) is judged only when the log
  // holds the ego this long past the run's end: a track's last samples are unreliable (the
  // shared AV2 scenes: the AV's last velocity near 0, positions slowing over the last 0.7 s
  // while the velocities do not).
  double log_comfort_margin_s = 0.5;
};

struct CollisionEvent {
  int step = 0;
  double t_s = 0.0;
  std::string agent_id, agent_type;
  bool at_fault = false;
  std::string kind;  // "stopped_ego", "rear", "stationary_agent", "front", "lateral"
  bool agent_fault = false;  // a reactive agent drove into the ego ("rear", "stopped_ego")
  bool ego_out_of_lane = false;  // "lateral": the ego straddled lanes or was off the drivable
                                 // surface (then, and only then, a lateral contact is at fault)
  double ego_speed_mps = 0.0;
  // The agent stands (below stationary_speed_mps), is log-replayed, and the logged ego's box
  // (the same geometry, at its logged pose) overlaps its box within 1 s of the contact: the
  // log drives through the same standing box, which no driver does through a car. A
  // detection that slides into the lane, or a box larger than the car (the default sizes,
  // where a log has none). Not at fault; listed as such. A moving agent the log meets stays
  // a collision (a constructed or generated log can hold a crash).
  bool log_overlap = false;
};

struct Percentiles {
  double p50 = 0, p90 = 0, p99 = 0, max = 0, mean = 0;
};
Percentiles ComputePercentiles(std::vector<double> values);  // zeros for no values

struct RunMetrics {
  std::string scenario_id, layout, ego_id, predictor, variant;
  std::string agents = "log";  // the agent policy (AgentPolicy)
  int reactive_agents = 0, replay_agents = 0;  // SimRun::agents
  std::map<std::string, std::string> replayed_ids;  // replayed agent -> reason (idm; ReplayReasons counts them)
  int replayed_steps = 0;         // sumo: agent-steps replayed (not in SUMO then; AgentsSummary)
  double sumo_start_error_m = 0;  // sumo: SUMO vs the log at the start, largest distance
  int agent_fault_collisions() const;
  std::string rare;  // generated scenes: the rare behaviour involved ("none"); real data: ""
  std::string no_reference;  // not empty: the run was not driven, why (SimRun::no_reference);
                             // the metrics below are then empty and aggregates leave it out
  int num_cycles = 0;
  double duration_s = 0.0;
  // Safety.
  std::vector<CollisionEvent> collisions;
  // Agents whose box already overlaps the ego's at the start (in the log, before any
  // control): listed, not counted as collisions.
  std::vector<std::string> initial_overlaps;
  // Agents whose track begins (first valid sample after the start, none the step before)
  // with their box already overlapping the ego's: a pedestrian first detected where the
  // closed-loop ego stands, after the logged car had left (another driver's seat, or an ego
  // slower than its log). No planner can avoid it; listed, not counted as collisions.
  std::vector<std::string> appeared_overlaps;
  bool collided() const { return !collisions.empty(); }
  bool at_fault_collision() const;
  double min_distance_m = std::numeric_limits<double>::infinity();
  std::string closest_agent;
  double min_ttc_s = std::numeric_limits<double>::infinity();
  double ttc_below_threshold_s = 0.0;  // time with TTC below ttc_threshold_s
  double off_drivable_s = 0.0;
  // Progress.
  double progress_m = 0.0;
  double logged_progress_m = std::numeric_limits<double>::quiet_NaN();  // NaN: no logged ego
  double progress_ratio = std::numeric_limits<double>::quiet_NaN();
  double target_speed_mps = 0.0;
  std::string target_speed_source;  // "given", "speed limit", "ego speed" (SimRun)
  // Speed and comfort.
  double mean_speed_mps = 0.0, max_speed_mps = 0.0;
  double min_lon_accel = 0.0, max_lon_accel = 0.0, max_abs_lat_accel = 0.0;
  double max_abs_yaw_rate = 0.0, max_abs_yaw_accel = 0.0;
  double max_abs_lon_jerk = 0.0, max_abs_jerk = 0.0;
  bool comfortable = true;
  std::vector<std::string> comfort_violations;  // e.g. "max_abs_lon_jerk 5.2 > 4.13"
  // The logged ego over the same steps, read the same way (its acceleration the central
  // difference of the logged speed, and the speed times that of the heading): the reference
  // the run's comfort is compared with. 1 comfortable, 0 not, -1 not judged (why in
  // logged_comfort_unjudged: the log does not hold the ego over the span and the margin).
  int logged_comfortable = -1;
  std::vector<std::string> logged_comfort_violations;
  std::string logged_comfort_unjudged;
  // Planner.
  int fallbacks = 0;             // cycles that returned a fallback
  int unverified_fallbacks = 0;  // of which not verified safe
  int budget_exhausted = 0;      // cycles whose SQP stopped at the budget (driven or not)
  int sharp_retries = 0;         // cycles solved again with weights.jerk (smooth_jerk_weight)
  int planned_stops = 0;         // cycles whose plan is the last-resort stop (stop_candidate)
  std::map<std::string, int> statuses;  // cycles per planner status (planner::ToString)
  // Why the ego fell back: one entry per fallback cycle (planner::Blocker), and counts per
  // kind ("collision", "corridor", "speed", "limits", "budget", "solver") and per blocking
  // agent ("agent 1234": cycles).
  struct BlockedCycle {
    int step = 0;
    std::string status;
    planner::Blocker blocker;
  };
  std::vector<BlockedCycle> blocked_cycles;
  std::map<std::string, int> blocker_kinds, blocking_agents;
  // Why the ego slowed, stopped or swerved without a fallback: cycles whose returned plan a
  // row held (planner::PlanSummary::limiter), and their counts per limiting agent id (or
  // "corridor").
  int limited_cycles = 0;
  std::map<std::string, int> limiting_agents;
  // The tracks the planner's forecast kept standing as parked (SimOptions::keep_parked), with
  // the number of cycles each.
  std::map<std::string, int> parked_agents;
  std::string budget;  // the planner budget the run used (SimRun::budget)
  Percentiles plan_ms, predict_ms, cycle_ms;
  std::vector<double> plan_times_ms, cycle_times_ms;  // per cycle (aggregate percentiles)
};

// Throws cogdrive::Error when the run holds no samples.
RunMetrics ComputeMetrics(const SimRun& run, const MetricsOptions& options = {});

// One JSON object (non-finite numbers as null).
std::string MetricsJson(const RunMetrics& m);
// Reads MetricsJson's output back (how `cogdrive sim --resume` reuses finished runs). Throws
// cogdrive::Error naming `source` and the field when a field is missing or mistyped.
RunMetrics MetricsFromJson(const std::string& text, const std::string& source);
// The run step by step (what `cogdrive sim` writes as trace.csv beside metrics.json), one
// row per ego sample after a header: step, t_s (s since the log's start), x, y (map frame,
// m), heading (rad), v (m/s), acceleration (plant state, m/s^2), jerk (applied, m/s^3),
// steering (rad), yaw_rate (rad/s); the comfort signals the metrics check (lon_accel m/s^2,
// lon_jerk m/s^3, lat_accel m/s^2, yaw_accel rad/s^2: the filtered derivatives); and the
// cycle planned from the sample: status, fallback kind, verified (1/0), its work (warm: 1 when
// warm-started from the previous plan; branches; sqp_iterations; qp_iterations, the interior-
// point iterations the work budget counts), the blocker (quoted; empty when the cycle
// returned a plan), agents, modes, qp_rows, stop (1: the planned stop), and the limiter of a
// returned plan (limiter: the agent id or "corridor", limiter_t_s: when, s from the cycle;
// empty when none held it). The last sample has no cycle (empty). Every column is deterministic
// under a work budget: no wall times.
std::string TraceCsv(const SimRun& run);
// One row per cycle: where its wall time went (ms: the whole cycle, the forecast, the plan
// and, inside the plan, the QP solves, the setup and the checks), with its SQP / QP
// iterations and the soft rows of its largest QP. Wall times differ from run to run (which
// is why they are not in trace.csv); `cogdrive sim` writes it as timing.csv.
std::string TimingCsv(const SimRun& run);

// scipy.signal.savgol_filter(v, window, order, deriv, delta = dt) in its default mode
// "interp": the least-squares polynomial of `order` over `window` samples around each
// sample (for an even window read half a sample after it, as scipy does), the first and
// last window / 2 samples from the polynomial of the first or last `window` samples; the
// window clamped to the series, the order below it. Its deriv-th derivative, in units of v
// per s^deriv.
std::vector<double> SavitzkyGolay(const std::vector<double>& v, int window, int order, int deriv, double dt);
// One line for the terminal; it ends with what held most of the run's plans, when a row did
// ("held by 199437 in 43/60": RunMetrics::limiting_agents).
std::string MetricsLine(const RunMetrics& m);

// Aggregates per (predictor, variant, agents) group, in order of first appearance.
struct AggregateRow {
  std::string predictor, variant, agents;
  int runs = 0;              // driven runs (the rates below are over these)
  int no_reference_runs = 0; // runs not driven for want of a reference (RunMetrics::no_reference)
  int collision_runs = 0, at_fault_runs = 0;
  int agent_fault_runs = 0;  // runs with a collision caused by a reactive agent
  double mean_min_distance_m = 0;   // over runs (finite values)
  double ttc_violation_rate = 0;    // runs with min TTC below the threshold
  double mean_progress_m = 0, mean_progress_ratio = 0;  // ratio over runs that have one
  double off_drivable_rate = 0;     // runs with any time off the drivable area
  double comfortable_rate = 0;
  // The logged ego's comfort where it is judged (RunMetrics::logged_comfortable): on how many
  // runs, the share comfortable, and the share of the runs comfortable where the log is
  // (NaN where there are none).
  int logged_comfort_runs = 0;
  double logged_comfortable_rate = 0;
  double comfortable_where_logged_rate = 0;
  double mean_speed_mps = 0;
  double fallback_rate = 0;         // fallback cycles / cycles
  double plan_p50_ms = 0, plan_p90_ms = 0, plan_max_ms = 0;  // over all cycles
  double cycle_p50_ms = 0;
};
std::vector<AggregateRow> Aggregate(const std::vector<RunMetrics>& runs);
std::string AggregateTable(const std::vector<AggregateRow>& rows);
// The runs on scenes with a rare behaviour (rare not empty and not "none").
std::vector<RunMetrics> RareRuns(const std::vector<RunMetrics>& runs);
// {"aggregate": rows, "aggregate_rare": rows of RareRuns (when there are any), "runs": [...]}.
std::string AggregateJson(const std::vector<AggregateRow>& rows, const std::vector<RunMetrics>& runs);
std::string AggregateCsv(const std::vector<RunMetrics>& runs);  // one row per run

}  // namespace cogdrive::sim
