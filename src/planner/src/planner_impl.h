// Private: the planner's implementation (Planner::Impl, planner.h), shared by its rooms:
//   planner.cpp    the options' checks, Plan (one cycle as named steps) and Setup
//   mode_tree.cpp  the forecast's boxes and relevance, branches (prune / merge), the tree,
//                  the nominal from the ego's own forecast
//   sqp_model.cpp  the nonlinear rollout and the local QP model (cost, dynamics, soft rows)
//                  with its exact-penalty merit
//   sqp_step.cpp   initial guesses (warm start, cold candidates, the tracking controller)
//                  and the SQP iterations with their line search
//   fallback.cpp   verification, the fallback trajectories and the cycle's result
// Frames and units as in planner.h: the planner's local frame has its origin at the ego's
// position (map-frame axes), metres, seconds, radians.
#pragma once

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <numeric>
#include <string>
#include <vector>

#include "cogdrive/core/error.h"
#include "cogdrive/planner/planner.h"
#include "reference_path.h"

namespace cogdrive::planner {
namespace detail {
constexpr int kX = 0, kY = 1, kV = 2, kPsi = 3, kA = 4, kDelta = 5;

using Clock = std::chrono::steady_clock;
inline double Since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

inline bool Fail(std::string* why, const std::string& msg) {
  if (why) *why = msg;
  return false;
}
inline bool Positive(double x) { return x > 0 && std::isfinite(x); }
inline bool NonNegative(double x) { return x >= 0 && std::isfinite(x); }

// Speed rows are added only this close (m/s) to a speed bound.
constexpr double kSpeedRowBand = 5.0;
// Lateral offset (m) per metre travelled along the path by which an initial corridor excess
// must be recovered (BuildModel): about a 9 deg approach; a stopped ego recovers nothing.
constexpr double kCorridorRecoveryPerMetre = 0.15;
// Lateral acceleration (m/s^2) of the curvature an initial heading error is straightened
// with, for the corridor's allowed swing (BuildModel): the reference's curve speed cap's.
constexpr double kSwingLateralAccel = 3.0;
// The comfortable braking fallback: inside nuPlan's comfort bounds (-4.05 m/s^2, 4.13 m/s^3).
constexpr double kComfortableDeceleration = 3.5;
constexpr double kComfortableJerk = 4.0;
// A mode whose box moves less than this over the horizon stands (m): the nudge passes
// standing agents, the follow reference follows them only where the lane leaves no room.
constexpr double kStandingMotionM = 1.0;
// The nudge's samples along the lane reference, m.
constexpr double kNudgeSpacingM = 1.0;
// Hyperplane rows of one (ego circle, agent) whose normals are closer than this (cosine of
// ~8 deg) are merged into one conservative row.
constexpr double kMergeCosine = 0.99;
// Collision rows inside a coarse node's interval (branch_step > 1): only for pairs whose
// clearance there is below this at the iterate, m.
constexpr double kBetweenActivationM = 2.0;

// A separating hyperplane being assembled: normal . c_ego >= bound.
struct Plane {
  Vec2 normal;
  double bound;
  int mode;  // the mode whose bound is the plane's
};

// One agent's box at one step of one mode, in the planner's local frame.
struct AgentBox {
  OrientedBox box;
  BoxFrame frame;  // box's corners and axes (when framed)
  double reach;  // half diagonal, m (quick rejection)
  double clearance;  // the rows' clearance to this agent, m (clearance_m, vulnerable_clearance_m)
  double speed;  // m/s, from the forecast (when framed)
  double cov_xx, cov_xy, cov_yy;
  // Right of way (safety.h): a waiting mode that gives way has the box, speed 0 and
  // covariance of where it stands from then on; any other mode that gives way, yields.
  bool yields;   // the agent yields to the ego here: no rows
  bool standing;  // held where it waits: speed 0
  // frame and speed computed: always for a relevant agent, on first use (Planner::Impl::
  // Framed) for the others, which only the clearance scans of the initial guesses read.
  bool framed;
};

// Where a box's corners lie about the reference point pr (ReferencePath::Project): the
// lateral offsets (m, + left) and the arc lengths (m) they span.
struct PathExtent {
  double lat_lo = kInf, lat_hi = -kInf, s_lo = kInf, s_hi = -kInf;
};
inline PathExtent ExtentAbout(const ReferencePath::Point& pr, const std::array<Vec2, 4>& corners) {
  const Vec2 tangent{pr.normal.y, -pr.normal.x};
  PathExtent e;
  for (const Vec2& c : corners) {
    const double lat = Dot(c - pr.point, pr.normal), s = pr.s + Dot(c - pr.point, tangent);
    e.lat_lo = std::min(e.lat_lo, lat);
    e.lat_hi = std::max(e.lat_hi, lat);
    e.s_lo = std::min(e.s_lo, s);
    e.s_hi = std::max(e.s_hi, s);
  }
  return e;
}

// Row tags: what a soft row constrains (why a cycle failed).
enum class RowKind : unsigned char { kNone, kCollision, kCorridor, kSpeed };
struct RowTag {
  RowKind kind = RowKind::kNone;
  int agent = -1, mode = -1, step = 0;
};

}  // namespace detail
using namespace detail;  // private header: the planner's own files only

struct Planner::Impl {
  explicit Impl(const PlannerOptions& o) : opt(o), tree_solver(o.tree_qp) {}

  struct Node {
    int parent = -1;
    int step = 0;
    int branch = -1;    // -1: root chain
    double weight = 1;  // cost weight (1 on the root, p_b on branch b)
    int span = 1;       // steps from its parent (options.branch_step on the branches)
  };
  struct BranchInfo {
    std::vector<int> modes;
    double probability = 1.0;
  };

  PlannerOptions opt;
  TreeQpSolver tree_solver;
  std::unique_ptr<IpoptQpSolver> ipopt_solver;

  // Per cycle.
  ReferencePath ref;
  Vec2 origin;
  double v_des = 0.0;
  int N = 0, nb = 0, K = 0, M = 0;
  double steer_max = 0.0;
  std::array<Vec2, 4> ego_corners;       // body frame
  double ego_reach = 0.0;                // half diagonal, m
  mutable std::vector<AgentBox> agent_boxes;  // [M][K][N+1] (frames filled in on use: Framed)
  const JointForecast* forecast_in = nullptr;  // the cycle's forecast (PrepareForecast)
  std::vector<char> relevant;            // [M]: may come near the ego's reachable corridor
  RightOfWay right_of_way;               // which modes yield to the ego, from when (safety.h)
  // Agents in a contact they made (Contacts, safety.h): excused while it lasts (ids, kept
  // across cycles: the at-fault call is made at the contact's start).
  std::vector<std::string> contacts_excused;
  bool previous_fell_back = false;       // the previous cycle returned a fallback
  bool previous_stopped = false;         // ... or its last-resort stop (PlanSummary::planned_stop)
  bool stopping = false;                 // the last-resort stop's SQP: the speed reference is 0
  double jerk_weight = 0.0;              // this solve's jerk weight (smooth_jerk_weight)
  // The reference path's segment nearest the ego (ReferencePath::ProjectNearest): where the
  // local projections of the ego's own states start. A search from the path's start can stop
  // in a local minimum on a sharp turn (the exit leg of a turn passing beside the approach).
  int ego_segment = 0;
  // Nominal (the ego's forecast; null without one): per node, the speed of the nominal into
  // the node's children (the initial guesses' timing) and which nominal path it tracks (-1:
  // none); the paths X̄ (local frame, steps 0..N) for the root (all modes) and per branch.
  const EgoForecast* ego_forecast = nullptr;
  std::vector<double> nominal_speed;
  std::vector<int> nominal_path_of;
  int nudge_path = -1;
  // nudge_reference: the lateral offset (m, + left) of the cost's reference from the lane
  // reference, every kNudgeSpacingM of its arc length (empty: none).
  std::vector<double> nudge_offset;
  double NudgeOffsetAt(double s) const;
  std::vector<ReferencePath> nominal_paths;
  std::vector<int> nominal_hint;
  std::vector<std::array<double, 3>> ego_cov;  // [N + 1]: the ego forecast's mean xx, xy, yy
  // The corridor rows' allowance for the start (PrepareCorridorStart), per side (0 left,
  // 1 right): the initial excess over the lane boundary (m), the outward swing of
  // straightening the heading (m) and the arc length it takes (m), counted from s_start
  // (the ego's arc length on the reference).
  struct CorridorStart {
    struct Side {
      double excess = -kInf, swing = 0.0, s_swing = 0.0;
      // What a row ds metres past the start may exceed the boundary by, with the node's
      // back-off: the excess and the swing, shrinking once the swing is done.
      double Allowed(double back_off, double ds) const {
        return std::max(0.0, excess + back_off + swing - kCorridorRecoveryPerMetre * std::max(0.0, ds - s_swing));
      }
    } side[2];
    double s_start = 0.0;
  } corridor_start;
  RowTag worst_tag, worst_tag_try, build_tag;
  // Every soft row's tag, node by node in the rows' order: of qp (row_tags) and of qp_try
  // (row_tags_try, filled by BuildModel; AcceptTry swaps them with the models).
  std::vector<RowTag> row_tags, row_tags_try;
  TrajectoryTree initial_guess;
  std::vector<BranchInfo> branches;
  std::vector<int> all_modes;
  std::vector<Node> nodes;
  std::vector<char> has_children;
  std::vector<int> child_span;  // [node] the span of its children (1 where it has none)
  std::vector<int> hints;
  int evaluations = 0;              // EvaluateTry calls this cycle (work_budget_evaluation_weight)
  std::vector<Plane> plane_buffer;  // BuildModel scratch (capacity kept across calls)
  std::vector<StateTrig> trig;      // BuildModel scratch: each node's StateTrig
  std::vector<double> steer_next;   // Rollout scratch: the steering bound for a node's children
  StateVector z_init;

  // Iterates and QP buffers.
  TreeQp qp, qp_try;
  TreeQpSolution qp_sol, qp_start;
  std::vector<StateVector> z, z_try;
  std::vector<InputVector> u, u_try;
  double max_violation = 0.0, max_violation_try = 0.0;

  // Previous plan (map frame), for warm start and fallback.
  bool has_previous = false;
  Trajectory previous;          // what was executed (fallback source)
  TrajectoryTree previous_tree; // the whole previous tree (warm-start source)

  // Agent a's box at step n of mode k: its frame and speed are valid for a relevant agent;
  // Framed(a, k, n) makes them valid for any agent.
  const AgentBox& Agent(int a, int k, int n) const {
    return agent_boxes[(static_cast<size_t>(a) * K + k) * (N + 1) + n];
  }
  const AgentBox& Framed(int a, int k, int n) const;
  // The largest change from the iterate's inputs u to `to` on the nodes with children, each
  // input scaled by its limit (jerk, steering rate): the SQP's step size.
  double InputChange(const std::vector<InputVector>& to) const {
    double change = 0.0;
    for (size_t i = 0; i < nodes.size(); ++i)
      if (has_children[i])
        change = std::max({change, std::abs(to[i][0] - u[i][0]) / opt.limits.max_jerk,
                           std::abs(to[i][1] - u[i][1]) / opt.limits.max_steering_rate});
    return change;
  }
  // Every node's state and input of the iterate (z, u) are finite, and there is one per node.
  bool IterateFinite() const {
    if (z.size() != nodes.size() || u.size() != nodes.size()) return false;
    for (size_t i = 0; i < nodes.size(); ++i)
      if (!z[i].allFinite() || !u[i].allFinite()) return false;
    return true;
  }

  // --- setup ----------------------------------------------------------------------------
  void PrepareForecast(const JointForecast& f);

  // Whether the ego at iterate state zi (at step `step`) must keep clear of agent box ab:
  // followers excused; a standing ego excused after the branching time, or throughout when
  // it is at rest now, or in the planned stop when stop_standing_excuse is set
  // (Responsibility in safety.h; PlannerOptions::stop_standing_excuse).
  // `forward`: the unit vector of zi's heading (cos, sin).
  bool Responsible(const StateVector& zi, Vec2 forward, const AgentBox& ab, int step) const {
    if (ab.yields) return false;
    const bool stopped_excuse = step > nb || z_init[kV] < opt.responsibility.stopped_speed_mps ||
                                (stopping && opt.stop_standing_excuse);
    return EgoResponsible({zi[kX], zi[kY]}, forward, zi[kV], opt.geometry.length_m, ab.box.center,
                          ab.speed, opt.responsibility, stopped_excuse);
  }

  // Gap between the ego's box (EgoFrame) and agent box ab, or +inf when the centres are
  // farther apart than `beyond` plus both half diagonals.
  double Gap(const BoxFrame& ego, int a, int k, int n, double beyond) const;
  // The ego's box at centre c (local frame), heading psi.
  // `forward` = (cos psi, sin psi) where the caller has it.
  BoxFrame EgoFrame(Vec2 c, double psi, Vec2 forward) const {
    return BoxFrame::Of({c, psi, opt.geometry.length_m, opt.geometry.width_m}, forward);
  }
  BoxFrame EgoFrame(Vec2 c, double psi) const { return EgoFrame(c, psi, {std::cos(psi), std::sin(psi)}); }

  // The nominal from the ego's forecast: the root follows the mean over all modes, a branch
  // the mean over its own modes when the ego forecast's modes are the joint modes. A path is
  // tracked only when it moves (>= 2 m) and stays inside the corridor: a forecast of the ego
  // that leaves the route (another turn, a model's stray mode) leaves the lane reference alone.
  void PrepareNominal(const EgoForecast& ef);

  // The nudge: the lane reference shifted sideways past the agents that stand in or beside
  // the ego's lane (their most probable mode moves < 1 m over the horizon), with
  // clearance_m + 0.2 m to spare, on the side needing the smaller shift, entered and left at
  // 0.2 m per metre. Cold candidates also follow it (nudge_path: its index in
  // nominal_paths, -1 when no standing agent is in the way): from behind a parked car the
  // separating planes point along the road, so the SQP started on the lane centre stays
  // behind it even where a pass exists (the witness: the logged driver).
  void PrepareNudge(const JointForecast& f);

  // Speed from step n to n + 1 of a path sampled at dt, capped at the speed limit (step 0
  // from the ego: only its part along the path's next step).
  std::vector<double> SpeedsAlong(const Polyline& line) const;

  // The ego's lateral standard deviation at node i across the unit normal n (corridor
  // back-off): the predicted covariance when there is an ego forecast, else the hand-set one.
  double EgoLateralStd(int i, Vec2 n) const;

  // Prune / merge rule (see planner.h).
  void SelectBranches(const JointForecast& f);

  void BuildTree();

  const std::vector<int>& ModesOf(int i) const {
    return nodes[i].branch < 0 ? all_modes : branches[nodes[i].branch].modes;
  }

  // --- rollout and model -----------------------------------------------------------------
  // One dt_s step of the bicycle model with the plant's clamps (acceleration and steering
  // within their bounds, no reversing), and `span` steps with the input held (plain Step
  // ones, or StepClamped ones).
  StateVector StepClamped(const StateVector& z, const InputVector& u) const;
  // StepClamped with the steering bound at the next speed (SteeringBoundAt(steer_max, ...,
  // v + dt a, z's steering, dt)) already known.
  StateVector StepClamped(const StateVector& z, const InputVector& u, double steer_at) const;
  StateVector StepSpan(const StateVector& z, const InputVector& u, int span, bool clamped = false) const;
  // `steps` dt_s steps back from z (an approximate inverse of Step; BuildModel's rows
  // inside a node's interval).
  StateVector BackStep(const StateVector& z, int steps) const;
  // Rolls `uin` out from z_init through the nonlinear model; inputs are clipped to the hard
  // limits (and so that acceleration / steering stay within theirs), written to *uout.
  // A node span steps from its parent is reached by span StepClamped steps, input held; a
  // node's input is clipped at the node's own rolled-out state.
  void Rollout(const std::vector<InputVector>& uin, std::vector<StateVector>* zout,
               std::vector<InputVector>* uout);

  // Builds the QP model at the iterate (zb, ub) into *m (cost, linearised dynamics, boxes,
  // soft rows) and returns the exact merit: nonlinear cost + penalty * sum of violations.
  // Linearised rows are exact at the iterate, so their residuals are the violations.
  // Rolls u_try out (clipping it to the limits) and builds its local model into qp_try;
  // returns the try's merit, its largest violation and its cost.
  double EvaluateTry(double* violation, double* cost);
  // The evaluated try becomes the current iterate.
  void AcceptTry(double violation);

  double BuildModel(const std::vector<StateVector>& zb, const std::vector<InputVector>& ub,
                    TreeQp* m, double* max_viol, double* cost_out);

  // --- initial guesses -------------------------------------------------------------------
  // The previous plan can seed this cycle when the ego is where it put it, one replanning
  // period later (within 0.5 m and 0.5 m/s).
  bool WarmStartUsable(const EgoState& ego) const;


  // Pure pursuit of the lane reference (or, with path >= 0, of that nominal path while it
  // lasts) at speed v_target.
  InputVector Controller(const StateVector& zi, double v_target, int* hint, int path = -1) const;

  // Rolls the tracking controller out over the tree; the input at node i aims at speed
  // v_node[i], along the nominal paths when follow_nominal.
  // path_override >= 0: every node follows that path of nominal_paths instead.
  // firm_stop: v_node is not read; every node brakes by StopJerk (the last-resort stop,
  // PlannerOptions::stop_candidate), steered by the lane controller.
  void ControllerRollout(const std::vector<double>& v_node, bool follow_nominal, int path_override,
                         std::vector<StateVector>* zo, std::vector<InputVector>* uo,
                         bool firm_stop = false);
  // The firm stop's jerk (m/s^3) at state zi for an interval of dt (s).
  double StopJerk(const StateVector& zi, double dt) const;

  // Smallest clearance (box gap less the clearance) of a single controller chain at target
  // speed v against `modes`, over the agents the ego is responsible for; along `path` of
  // nominal_paths (-1: the lane reference).
  double ChainClearance(double v, const std::vector<int>& modes, int path = -1);
  // What the cost tracks at arc length s (m along ref) and node step: the speed (m/s) and
  // the acceleration (m/s^2). The speed: the desired speed, reached from a faster start at
  // speed_ramp_deceleration (or along the speed-up profile from a slower one), capped on
  // curves (the cap knows the ego's start: ReferencePath::SetStart), and never below the
  // braking onset (BrakingOnsetFloor). The acceleration: the speed-up profile's or the
  // onset's where that is the speed reference, else 0; (v, a) referenced alike, the QP
  // follows the shaped profile instead of front-loading it.
  struct SpeedTarget {
    double v = 0.0, a = 0.0;
  };
  // On branch `branch` (-1: the root) the follow reference's (PrepareFollow) where it is lower.
  SpeedTarget Reference(double s, int step, int branch) const {
    if (stopping) return {0.0, 0.0};
    SpeedTarget r = FreeReference(s, step);
    if (follow_v.empty()) return r;
    const size_t row = static_cast<size_t>(branch + 1) * (N + 1) + std::clamp(step, 0, N);
    if (follow_v[row] < r.v) r = {follow_v[row], follow_a[row]};
    return r;
  }
  // The reference without a leader.
  SpeedTarget FreeReference(double s, int step) const {
    SpeedTarget r{v_des, 0.0};
    const double cap = ref.SpeedCap(s);
    if (!speed_up.empty()) {
      const size_t k = std::min(static_cast<size_t>(std::max(step, 0)), speed_up.size() - 1);
      r = {speed_up[k], speed_up_accel[k]};
    } else if (opt.speed_ramp_deceleration > 0) {
      r.v = std::max(r.v, z_init[kV] - opt.speed_ramp_deceleration * step * opt.dt_s);
    }
    if (cap < r.v) r = {cap, 0.0};
    double a_onset = 0.0;
    const double onset = BrakingOnsetFloor(step, &a_onset);
    if (onset > r.v) r = {onset, a_onset};
    return r;
  }
  // The follow reference (FollowOptions, planner.h) per row (0: the root, b + 1: branch b)
  // and step 0..N: speed (m/s, +inf where the row's modes have no leader) and acceleration
  // (m/s^2); empty when off or no mode has a leader.
  std::vector<double> follow_v, follow_a;
  void PrepareFollow(const JointForecast& f);
  // The braking onset's floor under the speed reference at node step (braking_onset_jerk):
  // its deceleration grows from min(a_0, 0) at J to D = max(speed_ramp_deceleration, -a_0),
  // then stays at D; the speed in m/s, its acceleration in *a (m/s^2); -inf when off.
  double BrakingOnsetFloor(int step, double* a) const {
    const double J = opt.braking_onset_jerk, t = step * opt.dt_s, a0 = std::min(z_init[kA], 0.0);
    if (!(J > 0)) return -kInf;
    const double D = std::max(opt.speed_ramp_deceleration, -a0);
    const double t1 = std::max(0.0, (D + a0) / J);  // when a0 - J t reaches -D
    const double tt = std::min(t, t1);
    *a = t <= t1 ? a0 - J * t : -D;
    return z_init[kV] + a0 * tt - 0.5 * J * tt * tt - D * (t - tt);
  }
  // The jerk-limited rise of the speed reference from a start slower than v_des
  // (speed_up_acceleration / speed_up_jerk), per step 0..N; empty: none (a start at or above
  // v_des, or the options off).
  std::vector<double> speed_up, speed_up_accel;  // m/s, m/s^2 per step
  double speed_up_v_des = -1.0;                   // the v_des they were made for
  void PrepareSpeedUp();

  // --- trajectories ----------------------------------------------------------------------
  // The point of ego state zs at `step` in the map frame (with the input held from it, when
  // given); PointOf: node i's.
  TrajectoryPoint PointAt(const StateVector& zs, int step, const InputVector* us) const;
  TrajectoryPoint PointOf(int i) const;

  TrajectoryTree MakeTree() const;

  double CorridorMargin(const Trajectory& traj) const;  // against ref (built from the corridor)

  int BestBranch() const;
  // The returned plan's limiter (PlanSummary::limiter): the earliest collision or corridor
  // row of qp (any node of the tree) within kLimiterMarginM of its bound at z.
  Blocker Limiter(const JointForecast& f) const;

  // Checks a complete tree (root vs all modes, branch vs its own); fills margins.
  // stand_by_s < inf (the last-resort stop): every branch is also checked against every
  // mode over the whole horizon, as a fallback is, and must stand still from stand_by_s on
  // (s after the cycle's start).
  bool VerifyTree(const TrajectoryTree& tree, const JointForecast& f, ConstraintMargins* margins,
                  Blocker* failed, double stand_by_s = kInf) const;

  static void Merge(const LimitReport& in, LimitReport* out);

  // --- fallback --------------------------------------------------------------------------
  void Fallback(const PlanningProblem& problem, PlanStatus status, const std::string& why,
                PlanSummary* s);

  // --- one cycle -------------------------------------------------------------------------
  // Plan's steps: Setup (frame, reference, forecast, mode tree, nominal), an initial guess
  // (WarmStart or ColdStart), RunSqp, then Finish (verification and the result). A Cycle holds
  // what they share.
  struct Cycle {
    Clock::time_point t_start;
    PlanSummary s;
    double merit = kInf, cost = 0.0;
    int qp_cap = std::numeric_limits<int>::max();  // OverBudget beyond this many QP iterations too
  };
  enum class SqpEnd { kDone, kBudget, kSolverFailure };

  PlanSummary Plan(const PlanningProblem& problem);

  // The cycle's fixed parts from the problem: the local frame at the ego, its initial state,
  // the reference path, the forecast's boxes and relevance, the branches, the tree, the nominal.
  void Setup(const PlanningProblem& problem);
  void ExcuseContacts(const PlanningProblem& problem);
  void PrepareCorridorStart();

  bool OverBudget(const Cycle& c) const;
  // PlannerOptions::stall_retry_qp_iterations: the cold retry of a stalled warm start; false
  // when its QP solver failed (the Summary then holds that fallback).
  bool RetryStall(const PlanningProblem& problem, TreeQpBackend* backend, Cycle* c, PlanStatus* status);
  // Whether any node of the iterate after the ego's own turns harder than
  // smooth_max_lateral_acceleration.
  bool TurnsTooHard() const;
  PlanSummary BudgetFallback(const PlanningProblem& problem, Cycle* c);

  // Cold start: the nominal and its perturbations first (the ego's own forecast), then the
  // lane-based candidates; the best by merit becomes the iterate.
  void ColdStart(Cycle* cycle);

  // Warm start: the previous tree shifted by the replanning period.
  void WarmStart(Cycle* c);

  // SQP from the iterate: QP, backtracking line search on the merit of the nonlinear rollout,
  // until converged, the real-time-iteration stop of a warm cycle, the iteration limit, the
  // budget, or a solver failure (then the fallback is already in c->s).
  SqpEnd RunSqp(const PlanningProblem& problem, TreeQpBackend* backend, bool warm, Cycle* c,
                PlanStatus* status);

  // Verification (model feasibility, then the independent geometric and limit checks) and
  // the result: the plan, or the fallback with what blocked the plan. stand_by_s: as
  // VerifyTree's.
  PlanSummary Finish(const PlanningProblem& problem, PlanStatus status, Cycle* c,
                     double stand_by_s = kInf);
};

}  // namespace cogdrive::planner
