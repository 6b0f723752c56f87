// cogdrive/planner/planner.h — the safety-stabilised trajectory-tree planner (the planning
// half of the CogDrive paper), meant to run every 0.1 s.
//
// The tree: a root chain on [0, T_b] that is kept safe against every mode of the forecast,
// then one branch per kept mode on (T_b, T], safe against its own mode(s) and with its cost
// weighted by the mode's probability. The ego follows a kinematic bicycle (vehicle.h).
// Each cycle: prune / merge modes, pick the initial guess, then run SQP: linearise the
// dynamics, cost and constraints at the iterate, solve the tree QP (tree_qp.h, or Ipopt
// behind the same interface), roll the new inputs out through the nonlinear model and
// accept by a backtracking line search on an exact-penalty merit function.
// Initial guess: when the ego is where the previous plan put it (within 0.5 m, 0.5 m/s),
// the previous tree shifted by one replanning period (real-time iteration: at most
// max_sqp_iterations_warm SQP iterations once the iterate meets the constraints, so
// convergence continues over the following cycles); otherwise the best by merit of a
// mode-weighted nominal guess and a few perturbed candidates (cold start), the lane-based
// ones also along the nudge: the lane reference shifted sideways past standing cars in or
// beside the lane (from behind one, the separating planes alone keep the SQP behind it).
//
// Nominal (the fusion): with the ego's own forecast (PlanningProblem::ego_forecast), the
// root tracks the path of X̄(t) = sum_k p_k Y^k_ego(t) and branch b that of the mean over its
// modes (weights.nominal, on the lateral offset; a path that leaves the corridor or does not
// move is not tracked), and the cold initial guesses follow their timing (the nominal, then
// perturbations: half its speed, the lane-based speeds, a stop); without one, the lane
// reference alone. The speed reference stays the desired speed: tracking the forecast's
// timing in closed loop is self-fulfilling (a stopped ego is forecast to stay stopped).
// Constraints (soft rows with an exact L1 penalty, so every QP is feasible):
//   separating hyperplanes between the ego's box and each agent's box, per (agent, group of
//     modes), rebuilt at every iterate: the normal a is the direction between the boxes'
//     closest points at the iterate; every ego corner j near the agent's side gets
//     a c_j(z) >= max_i a corner_i(agent) + clearance + min(beta sqrt(a Sigma a'), max_back_off)
//     (Sigma: the agent's predicted covariance); on nodes safe against several modes, modes
//     whose normals agree within ~8 deg share one row with the larger bound (conservative);
//     agents the ego is not responsible for (followers; modes that yield to it by right of
//     way, from their entry into its corridor on; Responsibility in safety.h) get none;
//   corridor: the lateral offset of the ego's four corners within the lane boundaries, less a
//     margin and beta times the ego's lateral std (its predicted covariance, see options);
//     acceptance tolerates the margin on the root and the whole back-off after T_b (there
//     the lane boundary itself is the limit: a contingency is replanned before it is driven);
//   speed 0 <= v <= max_speed (a row only within 5 m/s of a bound; the merit counts all).
// Hard boxes: |jerk|, |steering rate|, acceleration in [-max_dec, max_acc], |steering|.
// A plan whose nonlinear rollout violates a constraint by more than the tolerance, or fails
// the independent SafetyCheck / CheckLimits, is never returned as a plan: the fallback is.
//
// Mode rule: modes with p < min_mode_probability lose their branch but still constrain the
// root; modes whose every agent stays within merge_distance_m of a more probable mode (at
// every step) are merged into it (probabilities add; the branch stays safe against both);
// at most max_branches branches are kept (the most probable; a mode beyond them, like one
// under min_mode_probability, constrains the root only); branch weights are the kept
// probabilities renormalised to sum to 1. The default of 3 branches (the paper: one per
// mode, K = 6) halves the tree's nodes and its whole-cycle p99 on the real scenes, with
// fewer at-fault runs and more progress on the generated benchmark (docs/PLANNER.md,
// "Three branches"; docs/DEPARTURES.md).
//
// Fallback (status kFallback*): the previous plan's executed trajectory shifted by the
// elapsed time and continued with maximum braking, if it passes the checks against the new
// forecast; otherwise braking along the path within nuPlan's comfort bounds (3.5 m/s^2,
// 4 m/s^3) if that passes; otherwise maximum braking along the path; both along the lane's
// centreline first, then along the previous plan's path (fallback_brake_along_plan); last,
// the previous plan followed for 3, 2 or 1 s and braked from there (fallback_brake_earlier).
// Each is checked; the Summary says which was used and whether it passed.
//
// Example:
//   Planner planner(PlannerOptions{});           // set up once
//   for each tick: PlanSummary s = planner.Plan(problem);  // warm-started from last tick
//                  execute(s.execute);  log(s.BriefReport());
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "cogdrive/core/fields.h"
#include "cogdrive/planner/ipopt_qp.h"
#include "cogdrive/planner/problem.h"
#include "cogdrive/planner/safety.h"
#include "cogdrive/planner/tree_qp.h"
#include "cogdrive/planner/vehicle.h"

namespace cogdrive::planner {

struct PlannerWeights {
  double speed = 1.0;           // (v - v_ref)^2, per node, (m/s)^-2; v_ref = min(v_ramp(t),
                                // sqrt(3 m/s^2 / |path curvature|)), lowered ahead of curves
                                // for 2 m/s^2 braking (reference_path.h); v_ramp(t) =
                                // max(v_des, v_0 - speed_ramp_deceleration * t): an ego faster
                                // than desired is asked to slow down comfortably, not at once
  double lateral = 2.0;         // (lateral offset from the reference)^2, m^-2
  double heading = 4.0;         // (heading - reference heading)^2, rad^-2
  double acceleration = 0.5;    // a^2; (a - a_up)^2 where the speed-up profile (speed_up_jerk) is the reference
  double steering = 10.0;       // steering^2
  double jerk = 0.05;           // jerk^2 (must be > 0: keeps the QP strictly convex)
  double steering_rate = 5.0;   // steering_rate^2 (must be > 0)
  double comfort = 0.0;         // (a + comfort_deceleration)^2 where a < -comfort_deceleration,
                                // (m/s^2)^-2 per node: braking harder than comfortable costs.
                                // Off by default: 5 raised comfortable generated runs from
                                // 69.6 % to 75.8 % but added an at-fault front contact
                                // (docs/PLANNER.md)
  double excess_jerk = 0.0;     // (|jerk| - comfortable_jerk)^2 where |jerk| > comfortable_jerk,
                                // (m/s^3)^-2 per node: jerk beyond comfortable costs, while the
                                // hard bound stays limits.max_jerk (a preference, never a
                                // constraint). Off: 5 made the real runs less comfortable
                                // (3/12), nuPlan's fit reads a gentle ramp from the handover
                                // higher than a short steep one (docs/PLANNER.md)
  double nominal = 1.0;         // (lateral offset from the nominal's path)^2, m^-2: tracking
                                // of the ego's own forecast X̄ (EgoForecast; none without one)
  double constraint_penalty = 1000.0;  // exact L1 penalty per unit violation (m or m/s)
  bool IsValid(std::string* why) const;
};

enum class QpBackendType { kTree, kIpopt };

// The speed reference behind a leader (PlannerOptions::follow): per mode, a 1-D IDM rollout
// of the ego along the reference path behind the nearest agent ahead in that mode (one that
// drives along the path and overlaps the ego's strip; a standing one only where the lane
// leaves no room to pass it), a = a_max [1 - (v/v_free)^4 - (s*/gap)^2] (the free term only
// below v_free, the reference without a leader), s* = s0 + max(0, v T + v dv / (2 sqrt(a_max b))).
// A branch tracks the probability-weighted mean of its own modes' rollouts (the root, with
// `root`, the mean over every mode); the speed reference is the lower of it and the one
// without a leader. A preference: the collision rows stay what keeps the ego clear.
// Off: measured on the real and generated scenes, it did not make the runs more comfortable
// (docs/PLANNER.md *A speed reference behind the leader*).
struct FollowOptions : Fields<FollowOptions> {
  bool enabled = false;
  bool root = false;                            // the root tracks the mean over every mode too
  double headway_s = 1.2;                       // T, s
  double min_gap_m = 2.0;                       // s0, m (box to box)
  double acceleration_mps2 = 2.0;               // a_max
  double comfortable_deceleration_mps2 = 2.0;   // b
  double lateral_margin_m = 0.3;                // strip: half the ego's width plus this, m
  template <class Self, class F>
  static void VisitFields(Self& o, F& f) {
    f("enabled", o.enabled);
    f("root", o.root);
    f("headway_s", o.headway_s);
    f("min_gap_m", o.min_gap_m);
    f("acceleration_mps2", o.acceleration_mps2);
    f("comfortable_deceleration_mps2", o.comfortable_deceleration_mps2);
    f("lateral_margin_m", o.lateral_margin_m);
  }
};

struct PlannerOptions : Fields<PlannerOptions> {
  int horizon_steps = 50;       // T = horizon_steps * dt
  double dt_s = 0.1;            // s
  double branch_time_s = 1.0;   // T_b; must exceed replan_period_s and be < T
  // The branches' nodes every branch_step * dt_s after T_b (1: every step). Each node's
  // input is held over its interval (its dynamics: that many dt_s steps composed), its
  // stage cost weighs the interval, its rows sit at the node (and, for moving agents near
  // the ego there, at the steps between); the output tree is rolled out back to every dt_s
  // step, which the checks read. (horizon_steps - T_b / dt_s) must be a multiple of it.
  // 1 by default: at 2 the whole-cycle p99 on the real scenes falls from 35 to 26.5 ms, but
  // 2 unverified cycles appear on the real log and 2 more at-fault runs on the generated
  // scenes (docs/PLANNER.md *A coarser branch grid*).
  int branch_step = 1;
  double replan_period_s = 0.1; // how far the previous plan is shifted for warm start/fallback
  VehicleLimits limits;
  EgoGeometry geometry;
  PlannerWeights weights;
  // Safety.
  double clearance_m = 0.3;        // extra clearance in the hyperplane constraints
  // The same for agents whose box is shorter than responsibility.min_yielding_length_m
  // (pedestrians, cyclists, motorcycles: vulnerable road users), m; negative: clearance_m.
  double vulnerable_clearance_m = -1.0;
  double corridor_margin_m = 0.1;  // extra margin inside the lane boundaries
  double risk_beta = 1.0;          // standard deviations of back-off (covariance tightening)
  double max_back_off_m = 1.0;     // cap of an agent's back-off risk_beta sqrt(n' Sigma n), m
                                   // (a 5 s forecast's Sigma would otherwise close the road)
  double back_off_hold_s = 1.0;    // the back-offs' Sigma (agents' and the ego's lateral std
                                   // below) is the forecast's at min(t, this), s: the executed
                                   // root (T_b = 1 s) is backed off as forecast; a branch,
                                   // replanned before it is driven, keeps the root's end value
                                   // (a parked car's 5 s Sigma of 1-1.5 m in its pull-out modes
                                   // closed the pass its logged driver took, docs/PLANNER.md)
  // The ego's lateral standard deviation for the corridor back-off: from the ego's predicted
  // covariance (PlanningProblem::ego_forecast, sqrt(n' Sigma n) across the path), capped at
  // max_ego_lateral_std_m; without an ego forecast the hand-set
  // ego_lateral_std_m + ego_lateral_std_rate * t; both at t = min(t, back_off_hold_s).
  double max_ego_lateral_std_m = 0.5;
  double ego_lateral_std_m = 0.05;
  double ego_lateral_std_rate = 0.02;
  Responsibility responsibility;   // which agents the ego must keep clear of (safety.h)
  double speed_ramp_deceleration = 2.0;  // m/s^2: the speed reference falls from the start
                                         // speed to a lower desired speed at this rate (the
                                         // curve lead-in's); 0: a step to the desired speed
                                         // (on generated highway starts at 28 m/s against a
                                         // desired 15, the step braked at 8 m/s^2)
  // speed_up_jerk > 0: a start slower than v_des is given a jerk-limited speed reference,
  // rising from (v_0, max(a_0, 0)) with |da/dt| <= speed_up_jerk and a <= speed_up_acceleration
  // and easing off to a = 0 at v_des; the acceleration cost then refers to its acceleration.
  // Only the reference is shaped: constraints may still use up to limits.max_jerk.
  // 0 (default): a step to the desired speed, met at the jerk limit. Off because on the real
  // log it cost progress (speed_up_jerk 3: 10/12 runs >= 0.8 x, median 1.16 x, 7 unverified
  // fallbacks, against 11/12, 1.33, 0) for 2 more comfortable runs (docs/PLANNER.md).
  double speed_up_acceleration = 2.0;  // m/s^2
  double speed_up_jerk = 0.0;          // m/s^3
  // braking_onset_jerk > 0: the speed reference never falls faster than a braking onset from
  // the ego's start: a = min(a_0, 0) - J t down to -max(speed_ramp_deceleration, -a_0), then
  // that deceleration (the acceleration cost then refers to the onset's a where it is the
  // reference). The ramp down to a lower desired speed and the curve cap's deceleration
  // otherwise start as a step in acceleration, which the QP meets at the jerk limit. 0: off
  // (measured, not kept: docs/PLANNER.md *A braking onset*).
  double braking_onset_jerk = 0.0;     // m/s^3
  FollowOptions follow;                // the speed reference behind a leader (IDM; off)
  double comfortable_jerk = 3.0;       // m/s^3: |jerk| beyond it is penalised (weights.excess_jerk)
  // smooth_jerk_weight > 0: jerk where it is needed. Each cycle is first solved with this
  // jerk weight instead of weights.jerk; a solve that ends violating the constraints, or
  // turning harder than smooth_max_lateral_acceleration, is solved again (same start, same
  // work budget) with weights.jerk. 0: off (every solve at weights.jerk). The default since
  // 2026-12-24: 11/12 real runs and 63.8 % of the generated comfortable (7/12, 55.0 % off),
  // no at-fault run from any start (2), but 7.3 % fallback cycles on the real table (4.6)
  // and 0.93 x the logged progress (1.00) (docs/PLANNER.md *Jerk where it is needed, the
  // default*).
  double smooth_jerk_weight = 2.0;     // (m/s^3)^-2 per node, as weights.jerk
  // A smooth solve that meets the constraints is also solved again when any node of its tree
  // turns harder than this, v^2 tan(delta) / wheelbase (m/s^2): the curve cap is a speed
  // reference, not a row, and the smooth jerk weight can outweigh it (nuPlan's comfort bound
  // is 4.89). 0: only infeasibility retries.
  double smooth_max_lateral_acceleration = 4.0;  // m/s^2
  double comfort_deceleration = 3.5;   // m/s^2: harder braking is penalised (weights.comfort);
                                       // max_deceleration stays the limit (0: no penalty)
  double relevance_margin_m = 3.0;     // agents whose boxes never come this close to the
                                       // corridor stretch the ego can reach: no rows, no say in
                                       // mode merging (the independent check still covers them)
  double activation_distance_m = 10.0; // hyperplane rows only for pairs whose clearance at
                                       // the iterate is below this (m); re-selected every iterate
  // Modes.
  double min_mode_probability = 0.05;
  double merge_distance_m = 0.5;
  int max_branches = 3;
  // SQP.
  int max_sqp_iterations = 8;
  int max_sqp_iterations_warm = 1;   // real-time iteration: SQP iterations of a warm-started
                                     // cycle once its iterate meets constraint_tolerance (it
                                     // goes on, up to max_sqp_iterations, while it does not)
  int max_sqp_iterations_after_fallback = 2;  // a warm start from the previous cycle's
                                     // fallback that is still infeasible after this many SQP
                                     // iterations restarts cold at once (otherwise after
                                     // max_sqp_iterations): a braking ego's infeasible cycles
                                     // were the slowest, 20-29 ms of planning each
  double sqp_tolerance = 1e-2;       // stop when max |input change| (jerk, steering rate)
                                     // scaled by the limits falls below this ...
  double sqp_merit_tolerance = 1e-4; // ... or the merit decreases by less than this fraction
  double constraint_tolerance = 1e-2; // accepted violation of a soft row after SQP, m
  // Budgets; beyond either: fallback (kFallbackTimeBudget). The wall-clock guard is for
  // deployment; a work budget (QP iterations summed over the cycle) gives the same result on
  // any machine, at any load (benchmarks, tests and `cogdrive sim` use it). 0: no such budget.
  double time_budget_s = 0.08;        // wall clock, s
  int work_budget_qp_iterations = 0;  // interior-point iterations per cycle
  // With a work budget: each model build of the SQP (a line-search try, an initial-guess
  // candidate; about two interior-point iterations' time on the real scenes) counts this many
  // iterations against it too. 0: only the QP iterations count.
  double work_budget_evaluation_weight = 0.0;
  int num_candidates = 3;             // perturbed initial guesses besides the nominal (cold)
  // A warm start that stalls (PlanStatus::kStalled: the line search refused its first step;
  // most often a node where the ego stands, excused, and any step that moves it there meets
  // an agent the QP had no row for) is solved once more from the cold candidates with up to
  // this many more QP iterations; the cold plan is kept when it meets the constraints at a
  // lower merit, else the stalled warm plan. 0: off. 80 since 2026-12-25 16:40, with the
  // sim's standstill hold (docs/PLANNER.md *A standstill hold, and the stall retry with it*).
  int stall_retry_qp_iterations = 80;
  // A node where the iterate's ego stands (below responsibility.stopped_speed_mps) and is
  // excused only because it stands, beside an agent box it would have to keep clear of if it
  // moved (within the clearance and back-off), gets a soft row v <= 0.9 stopped_speed_mps:
  // the QP sees the edge of the excuse, which a step that starts the ego moving there meets
  // as a collision the model had no row for (the cause of most stalls, PlanStatus::kStalled).
  bool hold_excused_stand = false;
  // The last resort before a fallback: when every attempt ends infeasible, a firm stop (the
  // lane controller's steering, braking at up to stop_deceleration_mps2 with jerk up to
  // stop_jerk_mps3, released so that the speed reaches 0 with zero acceleration) seeds the
  // SQP with a speed reference of 0. The plan must meet the same rows and checks as any plan,
  // stand still at most stop_slack_s after the firm stop would, and clear every mode over the
  // whole horizon as a fallback must (PlanSummary::planned_stop); else the cycle falls back. The
  // speed-tracking candidates only approach 0 and creep on, so where only a standing ego is
  // clear (the stopped-ego excuse after the branching time) none of them becomes feasible.
  // The cycle after such a stop starts cold (docs/PLANNER.md *A planned stop before the
  // fallback*).
  bool stop_candidate = true;
  // When no fallback passes its check (every mode, the whole horizon): true executes the one
  // with the fewest expected collisions the ego would be responsible for (safety.h
  // ExpectedCollisions: the colliding agent modes' probabilities summed), ties to the later
  // first contact, then to maximum braking; false: maximum braking, unverified (docs/PLANNER.md
  // *The least risky fallback when none passes its check*).
  bool fallback_least_risk = true;
  // Out of budget with an iterate that misses the rows' margins: its most probable path (root
  // + best branch) is a fallback candidate after the previous plan, checked as every fallback
  // is (FallbackKind::kIterate; docs/PLANNER.md *Out of budget, the iterate's own path is a
  // fallback candidate*).
  bool fallback_iterate = true;
  // When neither braking along the corridor's centreline (shifted by the ego's offset;
  // comfortable, then maximum) passes its check, the same two along the previous plan's path
  // (when the ego is on it, as the previous-plan fallback requires) are tried, and driven if
  // they pass: an ego steering past a parked car brakes along the path that cleared it, not
  // along a line that turns it into the car. One that fails is not a least-risk candidate.
  // False: the centreline only (docs/PLANNER.md *Braking along the path the ego drives*).
  bool fallback_brake_along_plan = true;
  // When every fallback above fails its check and the ego is on the previous plan: that plan
  // followed for 3, then 2, then 1 s and braked along its path from there (comfortable, then
  // maximum) is tried, and driven if it passes: a plan whose own end meets a mode (a lead
  // car forecast slower than a cycle ago) brakes in time on the path that cleared the rest.
  // One that fails is not a least-risk candidate, so only unverified cycles change
  // (docs/PLANNER.md *The previous plan, braked earlier*).
  bool fallback_brake_earlier = true;
  // The cold start's candidate rollouts (the lane controller towards each candidate speed)
  // brake at most 3.5 m/s^2 and set braking in at most 4 m/s^3 (nuPlan's comfort bounds, as
  // the comfortable fallback) instead of at the vehicle limits; releasing the brakes and
  // speeding up keep the limits, and the planned stop's firm stop its own. A candidate the
  // SQP cannot improve (a stall) is driven as it is, so this shapes those plans. Off:
  // real comfort 9/12 -> 11/12, but one more at-fault generated run (docs/PLANNER.md
  // *Candidates that brake comfortably*).
  bool candidate_braking_comfort = false;
  // The cost's lateral term tracks the lane reference shifted past standing agents (the
  // nudge's shift, PrepareNudge, less its 0.2 m spare: clearance_m from the agent) instead of
  // the lane centre, past every standing agent whose pass fits inside the lane (the shifted
  // ego's side within the lane boundary): from behind a parked car the separating planes
  // point along the road, so an SQP pulled to the lane centre slows behind a car first met
  // at the horizon's end instead of steering past it. A car queued in the middle of the lane
  // needs a shift that does not fit: the reference stays on the lane centre there.
  bool nudge_reference = true;
  // The reference's berth, m: with nudge_reference, the lateral reference passes standing
  // agents this far from their boxes where that fits inside the lane (the collision rows
  // still ask only clearance_m). A driver leaves a parked car more than the minimum where
  // the lane allows it; a plan that passes at the minimum meets every wobble of the car's
  // detection and of its forecast at once. Values below clearance_m mean clearance_m (the
  // reference passes at the rows' own clearance: the default before 2026-12-25 15:30;
  // docs/PLANNER.md *A wider berth past parked cars*).
  double nudge_reference_clearance_m = 0.6;
  // The planned stop's rows excuse a standing ego on the root too, as the checks of every
  // plan and fallback do (SafetyCheck): the stop is kept clear of every mode while it moves,
  // not of an agent that would drive into it once it stands. Off: on the root only an ego at
  // rest at the cycle's start is excused, and a stop an agent would run into falls back to
  // braking, whose check excuses it (docs/PLANNER.md *The planned stop stands where a
  // fallback would*).
  bool stop_standing_excuse = true;
  double stop_slack_s = 0.5;  // s: the planned stop stands at most this long after the firm one
  double stop_deceleration_mps2 = 5.0;  // m/s^2, <= limits.max_deceleration
  double stop_jerk_mps3 = 8.0;          // m/s^3, <= limits.max_jerk
  QpBackendType backend = QpBackendType::kTree;
  TreeQpOptions tree_qp = [] {
    TreeQpOptions o;
    o.tolerance = 1e-6;  // each SQP iterate's QP needs no more
    return o;
  }();
  IpoptQpOptions ipopt_qp = [] {
    IpoptQpOptions o;
    o.tolerance = 1e-8;  // as tight as the tree solver's, relative
    return o;
  }();

  bool IsValid(std::string* why) const;

  // The one field list (core/fields.h: ForEachField): every option above, nested ones as
  // "weights.speed", "limits.max_jerk", ...; a field is an int, double, bool or
  // QpBackendType. Config files are read and written through it (sim/batch.h); IsValid
  // checks the values.
  template <class Self, class F>
  static void VisitFields(Self& o, F& f);
};

template <class Self, class F>
void PlannerOptions::VisitFields(Self& o, F& f) {
  f("horizon_steps", o.horizon_steps);
  f("dt_s", o.dt_s);
  f("branch_time_s", o.branch_time_s);
  f("branch_step", o.branch_step);
  f("replan_period_s", o.replan_period_s);
  VisitNested("limits", o.limits, f);
  f("geometry.length_m", o.geometry.length_m);
  f("geometry.width_m", o.geometry.width_m);
  f("geometry.wheelbase_m", o.geometry.wheelbase_m);
  f("weights.speed", o.weights.speed);
  f("weights.lateral", o.weights.lateral);
  f("weights.heading", o.weights.heading);
  f("weights.acceleration", o.weights.acceleration);
  f("weights.steering", o.weights.steering);
  f("weights.jerk", o.weights.jerk);
  f("weights.steering_rate", o.weights.steering_rate);
  f("weights.comfort", o.weights.comfort);
  f("weights.excess_jerk", o.weights.excess_jerk);
  f("weights.nominal", o.weights.nominal);
  f("weights.constraint_penalty", o.weights.constraint_penalty);
  f("clearance_m", o.clearance_m);
  f("vulnerable_clearance_m", o.vulnerable_clearance_m);
  f("corridor_margin_m", o.corridor_margin_m);
  f("risk_beta", o.risk_beta);
  f("max_back_off_m", o.max_back_off_m);
  f("back_off_hold_s", o.back_off_hold_s);
  f("max_ego_lateral_std_m", o.max_ego_lateral_std_m);
  f("ego_lateral_std_m", o.ego_lateral_std_m);
  f("ego_lateral_std_rate", o.ego_lateral_std_rate);
  f("responsibility.excuse_followers", o.responsibility.excuse_followers);
  f("responsibility.excuse_stopped_ego", o.responsibility.excuse_stopped_ego);
  f("responsibility.stopped_speed_mps", o.responsibility.stopped_speed_mps);
  f("responsibility.moving_speed_mps", o.responsibility.moving_speed_mps);
  f("responsibility.excuse_yielding", o.responsibility.excuse_yielding);
  f("responsibility.yield_deceleration_mps2", o.responsibility.yield_deceleration_mps2);
  f("responsibility.min_yielding_length_m", o.responsibility.min_yielding_length_m);
  f("speed_ramp_deceleration", o.speed_ramp_deceleration);
  f("speed_up_acceleration", o.speed_up_acceleration);
  f("speed_up_jerk", o.speed_up_jerk);
  f("braking_onset_jerk", o.braking_onset_jerk);
  VisitNested("follow", o.follow, f);
  f("comfortable_jerk", o.comfortable_jerk);
  f("smooth_jerk_weight", o.smooth_jerk_weight);
  f("smooth_max_lateral_acceleration", o.smooth_max_lateral_acceleration);
  f("comfort_deceleration", o.comfort_deceleration);
  f("relevance_margin_m", o.relevance_margin_m);
  f("activation_distance_m", o.activation_distance_m);
  f("min_mode_probability", o.min_mode_probability);
  f("merge_distance_m", o.merge_distance_m);
  f("max_branches", o.max_branches);
  f("max_sqp_iterations", o.max_sqp_iterations);
  f("max_sqp_iterations_warm", o.max_sqp_iterations_warm);
  f("max_sqp_iterations_after_fallback", o.max_sqp_iterations_after_fallback);
  f("sqp_tolerance", o.sqp_tolerance);
  f("sqp_merit_tolerance", o.sqp_merit_tolerance);
  f("constraint_tolerance", o.constraint_tolerance);
  f("time_budget_s", o.time_budget_s);
  f("work_budget_qp_iterations", o.work_budget_qp_iterations);
  f("work_budget_evaluation_weight", o.work_budget_evaluation_weight);
  f("num_candidates", o.num_candidates);
  f("stall_retry_qp_iterations", o.stall_retry_qp_iterations);
  f("hold_excused_stand", o.hold_excused_stand);
  f("stop_candidate", o.stop_candidate);
  f("fallback_least_risk", o.fallback_least_risk);
  f("fallback_iterate", o.fallback_iterate);
  f("fallback_brake_along_plan", o.fallback_brake_along_plan);
  f("fallback_brake_earlier", o.fallback_brake_earlier);
  f("candidate_braking_comfort", o.candidate_braking_comfort);
  f("nudge_reference", o.nudge_reference);
  f("nudge_reference_clearance_m", o.nudge_reference_clearance_m);
  f("stop_standing_excuse", o.stop_standing_excuse);
  f("stop_slack_s", o.stop_slack_s);
  f("stop_deceleration_mps2", o.stop_deceleration_mps2);
  f("stop_jerk_mps3", o.stop_jerk_mps3);
  f("backend", o.backend);
  f("tree_qp.max_iterations", o.tree_qp.max_iterations);
  f("tree_qp.tolerance", o.tree_qp.tolerance);
  f("tree_qp.step_fraction", o.tree_qp.step_fraction);
  f("tree_qp.min_initial_slack", o.tree_qp.min_initial_slack);
  f("tree_qp.initial_mu", o.tree_qp.initial_mu);
  f("tree_qp.stall_iterations", o.tree_qp.stall_iterations);
  f("ipopt_qp.tolerance", o.ipopt_qp.tolerance);
  f("ipopt_qp.max_iterations", o.ipopt_qp.max_iterations);
}

enum class PlanStatus {
  kConverged,            // SQP converged; the plan passed every check
  kIterationLimit,       // SQP stopped at max_sqp_iterations (or, warm-started, at
                         // max_sqp_iterations_warm, or at the budget with an iterate that
                         // meets the constraints: budget_exhausted); the plan passed every check
  kStalled,              // the SQP's first QP step (at least sqp_tolerance) did not lower the
                         // merit in any of the line search's tries: the plan is its start,
                         // unimproved (warm: the previous plan shifted, e.g. a fallback's
                         // braking), not a converged one; it passed every check
  kFallbackInfeasible,   // no plan met the constraints: fallback returned
  kFallbackTimeBudget,   // budget exceeded (wall clock or work, see the options) with an iterate
                         // that does not meet the constraints: fallback returned
  kFallbackSolverFailure // the QP solver failed: fallback returned
};
const char* ToString(PlanStatus status);

// kIterate: the SQP's last iterate out of budget (PlannerOptions::fallback_iterate).
enum class FallbackKind { kNone, kPreviousPlan, kComfortableBraking, kMaxBraking, kIterate };
const char* ToString(FallbackKind kind);

struct TrajectoryTree {
  Trajectory root;  // t = 0 .. T_b (root chain, inclusive)
  struct Branch {
    std::vector<int> modes;  // forecast modes this branch is safe against
    double probability = 0;  // renormalised weight of the branch
    Trajectory states;       // t = T_b + dt .. T
  };
  std::vector<Branch> branches;
  // root + branches[b].states.
  Trajectory Path(int branch) const;
};

// Per-constraint margins of the returned trajectory (>= 0 means satisfied).
struct ConstraintMargins {
  double collision_m = kInf;   // min box gap the ego is responsible for: root vs all modes, branch vs its own
  double corridor_m = kInf;    // min distance of the ego's sides inside the lane boundaries
  double max_slack = 0.0;      // largest soft-row violation in the last QP model (m)
  LimitReport limits;
};

// Why a cycle fell back: the constraint that blocked the plan (the largest violation at the
// last SQP iterate, or the failed independent check).
struct Blocker {
  std::string kind;      // "collision", "corridor", "speed", "limits", "budget", "solver";
                         // empty when the cycle returned a plan
  std::string agent_id;  // collision: the agent's track id
  int mode = -1;         // collision: the forecast mode
  double t_s = 0.0;      // when, s from the planning instant
  double amount = 0.0;   // violation (m, m/s) or, for a failed check, minus the clearance
  std::string detail;    // e.g. "jerk at t=1.30 s (by 0.2)"
  std::string Describe() const;  // "collision with 1234 (mode 2) at 1.3 s by 0.41"
  // As a limiter (PlanSummary::limiter): "collision with 1234 (mode 2) at 1.3 s" or
  // "corridor at 0.8 s"; the margin is left out (it is within kLimiterMarginM of 0).
  std::string DescribeLimit() const;
  // Who: the agent's id, else the kind ("corridor"): how metrics and traces count limiters.
  const std::string& Holder() const { return agent_id.empty() ? kind : agent_id; }
};

// A returned plan's limiter: the first row (in time) anywhere in its tree that holds it at
// its bound, within kLimiterMarginM (m): what the plan slows, stops or swerves for when it
// is not a fallback. A row on a branch the ego does not execute counts too: the root serves
// every branch, so a branch that must stop for its mode slows the root. kind "collision"
// (agent_id; mode: the forecast mode the row keeps clear of) or "corridor"; t_s from the
// planning instant; amount = the row's margin to its bound (m, >= -constraint_tolerance).
// Empty kind: no such row (the plan follows its speed reference and its lane freely), and on
// every fallback (whose Blocker says why).
inline constexpr double kLimiterMarginM = 0.05;

struct PlanSummary {
  PlanStatus status = PlanStatus::kFallbackSolverFailure;
  Blocker blocker;             // filled when a fallback is returned
  Blocker limiter;             // filled when a plan is returned and a row holds it (above)
  FallbackKind fallback = FallbackKind::kNone;
  bool verified_safe = false;  // passed SafetyCheck (+ CheckLimits) on what is returned
  bool planned_stop = false;   // the plan is the last-resort stop (PlannerOptions::stop_candidate)
  std::string message;
  TrajectoryTree tree;         // empty branches when a fallback is returned
  Trajectory execute;          // the trajectory to execute: root + most probable branch
  ConstraintMargins margins;
  RightOfWay right_of_way;     // the modes this cycle excused by right of way (safety.h)
                               // or by a contact the agent made (Contacts in safety.h)
  std::vector<std::string> excused_contacts;  // ids of the agents excused by a contact
  double cost = 0.0;           // the planner's objective (no penalties) of the returned tree;
                               // 0 when a fallback is returned
  int sqp_iterations = 0;
  int qp_iterations = 0;       // interior-point (or Ipopt) iterations, summed
  int qp_rows = 0;             // soft rows (collision, corridor, speed) of the largest QP
                               // solved: a QP iteration's cost grows with them
  int num_modes_kept = 0;
  bool warm_started = false;   // the previous plan, shifted, was the initial guess
  bool sharp_retry = false;    // the smooth solve (smooth_jerk_weight) ended infeasible or
                               // turning harder than smooth_max_lateral_acceleration, and
                               // this cycle was solved again with weights.jerk
  bool budget_exhausted = false;  // the SQP stopped at the cycle's budget (work or time);
                                  // its iterate was driven if it met the constraints
  double total_time_s = 0.0, qp_time_s = 0.0, setup_time_s = 0.0, check_time_s = 0.0;
  bool used_fallback() const { return fallback != FallbackKind::kNone; }
  std::string BriefReport() const;
};

// The independent check of what a Summary executes, against the modes it answers for: a
// tree's executed path (root + most probable branch) against every mode up to the branching
// time, then that branch's own modes; a fallback against every mode; the modes the cycle
// excused by right of way (plan.right_of_way) from their entry on, as the planner did.
// Its worst agent is what came closest.
SafetyReport ExecutedClearance(const PlanSummary& plan, const JointForecast& forecast,
                               const PlannerOptions& options);

class Planner {
 public:
  // Throws ConfigError when options are invalid.
  explicit Planner(PlannerOptions options = {});
  ~Planner();
  Planner(Planner&&) noexcept;
  Planner& operator=(Planner&&) noexcept;

  // One planning cycle. Throws ConfigError when the problem is malformed; every solver
  // outcome is a status in the Summary. Never returns NaN or an unchecked trajectory.
  PlanSummary Plan(const PlanningProblem& problem);
  // Forgets the previous plan (no warm start, no previous-plan fallback).
  void Reset();
  const PlannerOptions& options() const;
  // The tree QP built at the final SQP iterate of the last Plan() call (local frame centred
  // on the ego's position), for diagnostics, backend comparisons and benchmarks.
  const TreeQp& last_qp() const;
  // The initial guess of the last Plan() call (warm: the shifted previous tree; cold: the
  // best of the nominal and its perturbations), as a tree in the map frame.
  const TrajectoryTree& last_initial_guess() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cogdrive::planner
