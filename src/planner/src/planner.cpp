#include "cogdrive/planner/planner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <array>

#include "cogdrive/core/error.h"
#include "reference_path.h"

namespace cogdrive::planner {

namespace {

constexpr int kX = 0, kY = 1, kV = 2, kPsi = 3, kA = 4, kDelta = 5;

using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

bool Fail(std::string* why, const std::string& msg) {
  if (why) *why = msg;
  return false;
}
bool Positive(double x) { return x > 0 && std::isfinite(x); }
bool NonNegative(double x) { return x >= 0 && std::isfinite(x); }

// Speed rows are added only this close (m/s) to a speed bound.
constexpr double kSpeedRowBand = 5.0;
// Lateral offset (m) per metre travelled along the path by which an initial corridor excess
// must be recovered (BuildModel): about a 9 deg approach; a stopped ego recovers nothing.
constexpr double kCorridorRecoveryPerMetre = 0.15;
// The comfortable braking fallback: inside nuPlan's comfort bounds (-4.05 m/s^2, 4.13 m/s^3).
constexpr double kComfortableDeceleration = 3.5;
constexpr double kComfortableJerk = 4.0;
// Hyperplane rows of one (ego circle, agent) whose normals are closer than this (cosine of
// ~8 deg) are merged into one conservative row.
constexpr double kMergeCosine = 0.99;

// A separating hyperplane being assembled: normal . c_ego >= bound.
struct Plane {
  Vec2 normal;
  double bound;
  int mode;  // the mode whose bound is the plane's
};

// One agent's box at one step of one mode, in the planner's local frame.
struct AgentBox {
  OrientedBox box;
  std::array<Vec2, 4> corners;
  double reach;  // half diagonal, m (quick rejection)
  double speed;  // m/s, from the forecast
  double cov_xx, cov_xy, cov_yy;
};

// Row tags: what a soft row constrains (why a cycle failed).
enum class RowKind : unsigned char { kNone, kCollision, kCorridor, kSpeed };
struct RowTag {
  RowKind kind = RowKind::kNone;
  int agent = -1, mode = -1, step = 0;
};

}  // namespace

// ----------------------------------------------------------------------------- options

bool PlannerWeights::IsValid(std::string* why) const {
  if (!NonNegative(speed) || !NonNegative(lateral) || !NonNegative(heading) ||
      !NonNegative(acceleration) || !NonNegative(steering))
    return Fail(why, "weights.speed/lateral/heading/acceleration/steering: must be >= 0");
  if (!Positive(jerk) || !Positive(steering_rate))
    return Fail(why, "weights.jerk/steering_rate: must be > 0 (strict convexity of the QP)");
  if (!Positive(constraint_penalty)) return Fail(why, "weights.constraint_penalty: must be > 0");
  if (!NonNegative(nominal)) return Fail(why, "weights.nominal: must be >= 0");
  if (!NonNegative(comfort)) return Fail(why, "weights.comfort: must be >= 0");
  return true;
}

bool PlannerOptions::IsValid(std::string* why) const {
  if (horizon_steps < 2 || horizon_steps > 1000)
    return Fail(why, "horizon_steps: must be in [2, 1000]");
  if (!Positive(dt_s)) return Fail(why, "dt_s: must be > 0");
  if (!Positive(replan_period_s)) return Fail(why, "replan_period_s: must be > 0");
  if (!(branch_time_s > replan_period_s))
    return Fail(why, "branch_time_s: must exceed replan_period_s");
  const int nb = static_cast<int>(std::lround(branch_time_s / dt_s));
  if (nb < 1 || nb >= horizon_steps)
    return Fail(why, "branch_time_s: must be at least dt_s and shorter than the horizon");
  if (!limits.IsValid(why) || !geometry.IsValid(why) || !weights.IsValid(why)) return false;
  if (!NonNegative(clearance_m) || !NonNegative(corridor_margin_m) || !NonNegative(risk_beta) ||
      !NonNegative(ego_lateral_std_m) || !NonNegative(ego_lateral_std_rate) ||
      !NonNegative(max_back_off_m) || !NonNegative(max_ego_lateral_std_m))
    return Fail(why, "clearance_m/corridor_margin_m/risk_beta/max_back_off_m/*ego_lateral_std*: must be >= 0");
  if (!NonNegative(responsibility.stopped_speed_mps) || !NonNegative(responsibility.moving_speed_mps))
    return Fail(why, "responsibility.*: must be >= 0");
  if (!Positive(activation_distance_m)) return Fail(why, "activation_distance_m: must be > 0");
  if (!NonNegative(relevance_margin_m)) return Fail(why, "relevance_margin_m: must be >= 0");
  if (!NonNegative(comfort_deceleration)) return Fail(why, "comfort_deceleration: must be >= 0");
  if (!(min_mode_probability >= 0 && min_mode_probability < 1))
    return Fail(why, "min_mode_probability: must be in [0, 1)");
  if (!NonNegative(merge_distance_m)) return Fail(why, "merge_distance_m: must be >= 0");
  if (max_branches < 1) return Fail(why, "max_branches: must be >= 1");
  if (max_sqp_iterations < 1) return Fail(why, "max_sqp_iterations: must be >= 1");
  if (max_sqp_iterations_warm < 1 || max_sqp_iterations_warm > max_sqp_iterations)
    return Fail(why, "max_sqp_iterations_warm: must be in [1, max_sqp_iterations]");
  if (!Positive(sqp_tolerance)) return Fail(why, "sqp_tolerance: must be > 0");
  if (!NonNegative(sqp_merit_tolerance)) return Fail(why, "sqp_merit_tolerance: must be >= 0");
  if (!Positive(constraint_tolerance)) return Fail(why, "constraint_tolerance: must be > 0");
  if (!NonNegative(time_budget_s)) return Fail(why, "time_budget_s: must be >= 0 (0: no wall-clock budget)");
  if (work_budget_qp_iterations < 0)
    return Fail(why, "work_budget_qp_iterations: must be >= 0 (0: no work budget)");
  if (num_candidates < 0 || num_candidates > 4) return Fail(why, "num_candidates: in [0, 4]");
  if (!tree_qp.IsValid(why) || !ipopt_qp.IsValid(why)) return false;
  return true;
}

const char* ToString(PlanStatus status) {
  switch (status) {
    case PlanStatus::kConverged: return "converged";
    case PlanStatus::kIterationLimit: return "iteration_limit";
    case PlanStatus::kFallbackInfeasible: return "fallback_infeasible";
    case PlanStatus::kFallbackTimeBudget: return "fallback_time_budget";
    case PlanStatus::kFallbackSolverFailure: return "fallback_solver_failure";
  }
  return "unknown";
}

const char* ToString(FallbackKind kind) {
  switch (kind) {
    case FallbackKind::kNone: return "none";
    case FallbackKind::kPreviousPlan: return "previous_plan";
    case FallbackKind::kComfortableBraking: return "comfortable_braking";
    case FallbackKind::kMaxBraking: return "max_braking";
  }
  return "unknown";
}

Trajectory TrajectoryTree::Path(int branch) const {
  Trajectory out = root;
  if (branch >= 0 && branch < static_cast<int>(branches.size()))
    out.insert(out.end(), branches[branch].states.begin(), branches[branch].states.end());
  return out;
}

std::string PlanSummary::BriefReport() const {
  char buf[400];
  std::snprintf(buf, sizeof(buf),
                "%s%s%s%s: %d SQP / %d QP iterations, %d branches, %.2f ms (QP %.2f ms), "
                "clearance %.2f m, corridor %.2f m, slack %.2g%s%s",
                ToString(status), used_fallback() ? " (" : "",
                used_fallback() ? ToString(fallback) : "",
                used_fallback() ? (verified_safe ? ", verified safe)" : ", NOT verified safe)")
                                : "",
                sqp_iterations, qp_iterations, num_modes_kept, 1e3 * total_time_s,
                1e3 * qp_time_s, margins.collision_m, margins.corridor_m, margins.max_slack,
                message.empty() ? "" : "; ", message.c_str());
  return buf;
}

std::string Blocker::Describe() const {
  if (kind.empty()) return "";
  char buf[240];
  if (kind == "collision")
    std::snprintf(buf, sizeof(buf), "collision with %s (mode %d) at %.1f s by %.2f m",
                  agent_id.c_str(), mode, t_s, amount);
  else if (kind == "corridor" || kind == "speed")
    std::snprintf(buf, sizeof(buf), "%s at %.1f s by %.2f %s", kind.c_str(), t_s, amount,
                  kind == "speed" ? "m/s" : "m");
  else
    std::snprintf(buf, sizeof(buf), "%s%s%s", kind.c_str(), detail.empty() ? "" : ": ",
                  detail.c_str());
  return buf;
}

// ----------------------------------------------------------------------------- planner

struct Planner::Impl {
  explicit Impl(const PlannerOptions& o) : opt(o), tree_solver(o.tree_qp) {}

  struct Node {
    int parent = -1;
    int step = 0;
    int branch = -1;    // -1: root chain
    double weight = 1;  // cost weight (1 on the root, p_b on branch b)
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
  std::vector<AgentBox> agent_boxes;     // [M][K][N+1]
  std::vector<char> relevant;            // [M]: may come near the ego's reachable corridor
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
  std::vector<ReferencePath> nominal_paths;
  std::vector<int> nominal_hint;
  RowTag worst_tag, worst_tag_try, build_tag;
  TrajectoryTree initial_guess;
  std::vector<BranchInfo> branches;
  std::vector<int> all_modes;
  std::vector<Node> nodes;
  std::vector<char> has_children;
  std::vector<int> hints;
  std::vector<Plane> plane_buffer;  // BuildModel scratch (capacity kept across calls)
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

  const AgentBox& Agent(int a, int k, int n) const {
    return agent_boxes[(static_cast<size_t>(a) * K + k) * (N + 1) + n];
  }

  // --- setup ----------------------------------------------------------------------------
  void PrepareForecast(const JointForecast& f) {
    M = static_cast<int>(f.agents.size());
    K = M > 0 ? f.NumModes() : 0;
    agent_boxes.resize(static_cast<size_t>(M) * K * (N + 1));
    for (int a = 0; a < M; ++a) {
      const AgentForecastTrack& track = f.agents[a];
      for (int k = 0; k < K; ++k)
        for (int n = 0; n <= N; ++n) {
          const ForecastState s = f.At(a, k, n * opt.dt_s);
          AgentBox& ab = agent_boxes[(static_cast<size_t>(a) * K + k) * (N + 1) + n];
          ab.box = OrientedBox{Vec2{s.x, s.y} - origin, s.heading, track.length_m, track.width_m};
          ab.corners = ab.box.Corners();
          ab.reach = 0.5 * std::hypot(track.length_m, track.width_m);
          ab.speed = ForecastSpeed(f, a, k, n * opt.dt_s);
          ab.cov_xx = s.cov_xx;
          ab.cov_xy = s.cov_xy;
          ab.cov_yy = s.cov_yy;
        }
    }
    // Relevance: an agent matters when some mode brings its box, at some step, within
    // relevance_margin_m of the corridor (across the path) and of the stretch of it the ego
    // can reach by then (along the path: from behind the ego to v0 t + a_max t^2 / 2 ahead).
    // Irrelevant agents get no rows and do not keep modes apart; the independent check still
    // covers every agent. Agents are projected onto the nearest stretch of the whole path
    // (ProjectNearest): a local search from the path's start missed a car standing on the
    // exit leg of a sharp turn (08a8b0c9), which then had no rows and failed the check.
    relevant.assign(M, 0);
    int hint0 = ego_segment;
    const double s0 = ref.Project({0.0, 0.0}, &hint0).s;
    const double v0 = std::max(0.0, z_init[kV]);
    for (int a = 0; a < M; ++a) {
      for (int k = 0; k < K && !relevant[a]; ++k) {
        int hint = 0;
        for (int n = 0; n <= N && !relevant[a]; n += 2) {
          const AgentBox& ab = Agent(a, k, n);
          const double t = n * opt.dt_s;
          const double reach = std::min(v0 * t + 0.5 * opt.limits.max_acceleration * t * t,
                                        opt.limits.max_speed_mps * t);
          const ReferencePath::Point pr = ref.ProjectNearest(ab.box.center, &hint);
          const double margin = opt.relevance_margin_m + ab.reach + ego_reach;
          const bool across = pr.lateral <= pr.left + margin && -pr.lateral <= pr.right + margin;
          const bool along = pr.s >= s0 - margin && pr.s <= s0 + reach + margin;
          relevant[a] = across && along;
        }
      }
    }
  }

  // Whether the ego at iterate state zi (at step `step`) must keep clear of agent box ab:
  // followers excused; a standing ego excused after the branching time, or throughout when
  // it is at rest now (Responsibility in safety.h).
  bool Responsible(const StateVector& zi, const AgentBox& ab, int step) const {
    const bool stopped_excuse = step > nb || z_init[kV] < opt.responsibility.stopped_speed_mps;
    return EgoResponsible({zi[kX], zi[kY]}, zi[kPsi], zi[kV], opt.geometry.length_m, ab.box.center,
                          ab.box.heading, ab.speed, opt.responsibility, stopped_excuse);
  }

  // Gap between the ego's box at (x, y, psi) and agent box ab, or +inf when the centres are
  // farther apart than `beyond` plus both half diagonals.
  double Gap(Vec2 c, double psi, const AgentBox& ab, double beyond) const {
    if (Distance(c, ab.box.center) - ego_reach - ab.reach > beyond) return kInf;
    const OrientedBox ego{c, psi, opt.geometry.length_m, opt.geometry.width_m};
    return SeparateBoxes(ego, ab.box).distance;
  }

  // The nominal from the ego's forecast: the root follows the mean over all modes, a branch
  // the mean over its own modes when the ego forecast's modes are the joint modes. A path is
  // tracked only when it moves (>= 2 m) and stays inside the corridor: a forecast of the ego
  // that leaves the route (another turn, a model's stray mode) leaves the lane reference alone.
  void PrepareNominal(const EgoForecast& ef) {
    ego_forecast = ef.empty() ? nullptr : &ef;
    const size_t count = nodes.size();
    nominal_speed.assign(count, v_des);
    nominal_path_of.assign(count, -1);
    nominal_hint.assign(count, 0);
    nominal_paths.clear();
    if (!ego_forecast) return;
    const bool joint = static_cast<int>(ef.modes.size()) == K && K > 0;
    static const std::vector<int> kAll;
    auto subset_of = [&](int path) -> const std::vector<int>& {
      return path > 0 && joint ? branches[path - 1].modes : kAll;
    };
    const int num_paths = 1 + (joint ? static_cast<int>(branches.size()) : 0);
    std::vector<char> usable(num_paths, 0);
    std::vector<std::vector<double>> nominal_speed_of;
    for (int path = 0; path < num_paths; ++path) {
      Polyline line = {Vec2{0.0, 0.0}};
      double length = 0.0;
      bool inside = true;
      int hint = ego_segment;
      for (int n = 1; n <= N; ++n) {
        const ForecastState m = ef.Mean(n * opt.dt_s, subset_of(path));
        const Vec2 q = Vec2{m.x, m.y} - origin;
        length += Distance(q, line.back());
        line.push_back(q);
        const ReferencePath::Point pr = ref.Project(q, &hint);
        inside = inside && pr.lateral <= pr.left && -pr.lateral <= pr.right;
      }
      usable[path] = inside && length >= 2.0;
      nominal_speed_of.push_back(SpeedsAlong(line));
      nominal_paths.emplace_back();
      nominal_paths.back().Build(Corridor{line, line, line}, {0.0, 0.0}, 0.5);
    }
    for (size_t i = 0; i < count; ++i) {
      const Node& node = nodes[i];
      const int path = node.branch >= 0 && joint ? node.branch + 1 : 0;
      if (usable[path]) nominal_path_of[i] = path;
      nominal_speed[i] = nominal_speed_of[path][std::min(node.step, N - 1)];
    }
  }

  // Speed from step n to n + 1 of a path sampled at dt, capped at the speed limit.
  std::vector<double> SpeedsAlong(const Polyline& line) const {
    std::vector<double> v;
    for (size_t n = 0; n + 1 < line.size(); ++n)
      v.push_back(std::min(Distance(line[n + 1], line[n]) / opt.dt_s, opt.limits.max_speed_mps));
    return v;
  }

  // The ego's lateral standard deviation at node i across the unit normal n (corridor
  // back-off): the predicted covariance when there is an ego forecast, else the hand-set one.
  double EgoLateralStd(int i, Vec2 n) const {
    const double t = nodes[i].step * opt.dt_s;
    if (!ego_forecast) return opt.ego_lateral_std_m + opt.ego_lateral_std_rate * t;
    if (nodes[i].step == 0) return 0.0;
    const ForecastState m = ego_forecast->Mean(t);
    const double var = n.x * n.x * m.cov_xx + 2 * n.x * n.y * m.cov_xy + n.y * n.y * m.cov_yy;
    return std::min(std::sqrt(std::max(var, 0.0)), opt.max_ego_lateral_std_m);
  }

  // Prune / merge rule (see planner.h).
  void SelectBranches(const JointForecast& f) {
    branches.clear();
    all_modes.resize(K);
    std::iota(all_modes.begin(), all_modes.end(), 0);
    if (K == 0) {
      branches.push_back({{}, 1.0});
      return;
    }
    std::vector<int> order = all_modes;
    std::stable_sort(order.begin(), order.end(), [&f](int a, int b) {
      return f.mode_probabilities[a] > f.mode_probabilities[b];
    });
    std::vector<int> representative;
    for (int k : order) {
      const double p = f.mode_probabilities[k];
      if (p < opt.min_mode_probability && !branches.empty()) continue;
      bool merged = false;
      for (size_t b = 0; b < branches.size() && !merged; ++b) {
        const int r = representative[b];
        double worst = 0.0;
        for (int a = 0; a < M && worst <= opt.merge_distance_m; ++a)
          for (int n = 1; n <= N && relevant[a]; ++n) {
            const AgentBox &bk = Agent(a, k, n), &br = Agent(a, r, n);
            const double dh = std::abs(WrapAngle(bk.box.heading - br.box.heading));
            worst = std::max({worst, Distance(bk.box.center, br.box.center) + 0.5 * bk.box.length_m * dh});
            if (worst > opt.merge_distance_m) break;
          }
        if (worst <= opt.merge_distance_m) {
          branches[b].modes.push_back(k);
          branches[b].probability += p;
          merged = true;
        }
      }
      if (!merged && static_cast<int>(branches.size()) < opt.max_branches) {
        branches.push_back({{k}, p});
        representative.push_back(k);
      }
    }
    double total = 0.0;
    for (const BranchInfo& b : branches) total += b.probability;
    for (BranchInfo& b : branches)
      b.probability = total > 0 ? b.probability / total : 1.0 / branches.size();
  }

  void BuildTree() {
    nodes.clear();
    for (int n = 0; n <= nb; ++n) nodes.push_back({n - 1, n, -1, 1.0});
    for (size_t b = 0; b < branches.size(); ++b)
      for (int n = nb + 1; n <= N; ++n) {
        const int parent = n == nb + 1 ? nb : static_cast<int>(nodes.size()) - 1;
        nodes.push_back({parent, n, static_cast<int>(b), branches[b].probability});
      }
    const size_t count = nodes.size();
    has_children.assign(count, 0);
    for (size_t i = 1; i < count; ++i) has_children[nodes[i].parent] = 1;
    hints.assign(count, ego_segment);
    qp.nodes.resize(count);
    qp_try.nodes.resize(count);
    // Zeros, not resize(): Eigen's fixed-size vectors are left uninitialised by a resize,
    // and a stale or garbage entry made a run's result depend on what the heap held before
    // (a scene simulated alone and inside a folder gave different runs; found by valgrind).
    z.assign(count, StateVector::Zero());
    u.assign(count, InputVector::Zero());
    z_try.assign(count, StateVector::Zero());
    u_try.assign(count, InputVector::Zero());
  }

  const std::vector<int>& ModesOf(int i) const {
    return nodes[i].branch < 0 ? all_modes : branches[nodes[i].branch].modes;
  }

  // --- rollout and model -----------------------------------------------------------------
  // Rolls `uin` out from z_init through the nonlinear model; inputs are clipped to the hard
  // limits (and so that acceleration / steering stay within theirs), written to *uout.
  void Rollout(const std::vector<InputVector>& uin, std::vector<StateVector>* zout,
               std::vector<InputVector>* uout) const {
    const VehicleLimits& L = opt.limits;
    const double dt = opt.dt_s;
    (*zout)[0] = z_init;
    for (size_t i = 0; i < nodes.size(); ++i) {
      InputVector ui = InputVector::Zero();
      if (has_children[i]) {
        const StateVector& zi = (*zout)[i];
        ui = uin[i];
        if (!ui.allFinite()) ui.setZero();
        const double jlo = std::max(-L.max_jerk, (-L.max_deceleration - zi[kA]) / dt);
        const double jhi = std::min(L.max_jerk, (L.max_acceleration - zi[kA]) / dt);
        const double wlo = std::max(-L.max_steering_rate, (-steer_max - zi[kDelta]) / dt);
        const double whi = std::min(L.max_steering_rate, (steer_max - zi[kDelta]) / dt);
        ui[0] = std::clamp(ui[0], std::min(jlo, 0.0), std::max(jhi, 0.0));
        ui[1] = std::clamp(ui[1], std::min(wlo, 0.0), std::max(whi, 0.0));
      }
      (*uout)[i] = ui;
      if (i == 0) continue;
      const int p = nodes[i].parent;
      StateVector zn = Step((*zout)[p], (*uout)[p], dt, opt.geometry.wheelbase_m);
      zn[kA] = std::clamp(zn[kA], -L.max_deceleration, L.max_acceleration);
      zn[kDelta] = std::clamp(zn[kDelta], -steer_max, steer_max);
      zn[kV] = std::max(zn[kV], 0.0);  // at rest the brakes hold the car (as the plant does)
      (*zout)[i] = zn;
    }
  }

  // Builds the QP model at the iterate (zb, ub) into *m (cost, linearised dynamics, boxes,
  // soft rows) and returns the exact merit: nonlinear cost + penalty * sum of violations.
  // Linearised rows are exact at the iterate, so their residuals are the violations.
  // Rolls u_try out (clipping it to the limits) and builds its local model into qp_try;
  // returns the try's merit, its largest violation and its cost.
  double EvaluateTry(double* violation, double* cost) {
    Rollout(u_try, &z_try, &u_try);
    const double merit = BuildModel(z_try, u_try, &qp_try, violation, cost);
    worst_tag_try = build_tag;
    return merit;
  }
  // The evaluated try becomes the current iterate.
  void AcceptTry(double violation) {
    max_violation = violation;
    worst_tag = worst_tag_try;
    std::swap(z, z_try);
    std::swap(u, u_try);
    std::swap(qp, qp_try);
  }

  double BuildModel(const std::vector<StateVector>& zb, const std::vector<InputVector>& ub,
                    TreeQp* m, double* max_viol, double* cost_out) {
    const PlannerWeights& W = opt.weights;
    const VehicleLimits& L = opt.limits;
    const double rho = W.constraint_penalty;
    double cost = 0.0, penalty = 0.0, worst = 0.0;
    build_tag = RowTag{};
    m->z0 = z_init;
    // An ego that starts outside the tightened corridor (a closed-loop ego drifted, or a
    // narrow lane), or pointing out of it (a logged pose at an angle to the route), cannot be
    // inside it 0.1 s later: each side's initial excess, plus the outward excursion of
    // straightening a heading error d at half the curvature limit (d^2 / (2 kappa), over d /
    // kappa metres), is allowed, then shrinks with the distance travelled, so the rows ask
    // for a recovery, not the impossible.
    double excess_left = -kInf, excess_right = -kInf, s_start = 0.0;
    double swing_left = 0.0, swing_right = 0.0, s_swing_left = 0.0, s_swing_right = 0.0;
    {
      const double kappa = 0.5 * opt.limits.max_curvature;
      int hint0 = 0;
      const double dpsi = WrapAngle(z_init[kPsi] - ref.ProjectNearest({z_init[kX], z_init[kY]}, &hint0).heading);
      swing_left = dpsi > 0 ? dpsi * dpsi / (2 * kappa) : 0.0;
      s_swing_left = dpsi > 0 ? dpsi / kappa : 0.0;
      swing_right = dpsi < 0 ? dpsi * dpsi / (2 * kappa) : 0.0;
      s_swing_right = dpsi < 0 ? -dpsi / kappa : 0.0;
      const Pose2 pose0{{z_init[kX], z_init[kY]}, z_init[kPsi]};
      for (int j = 0; j < 4; ++j) {
        const Vec2 o = ego_corners[j];
        int hint = 0;
        const ReferencePath::Point pc = ref.ProjectNearest(pose0.ToParent(o), &hint);
        const double back_off0 = opt.corridor_margin_m + opt.risk_beta * EgoLateralStd(0, pc.normal);
        if (j == 0) s_start = pc.s;
        if (o.y > 0) excess_left = std::max(excess_left, pc.lateral + back_off0 - pc.left);
        else excess_right = std::max(excess_right, -pc.lateral + back_off0 - pc.right);
      }
    }
    for (size_t i = 0; i < nodes.size(); ++i) {
      TreeQpNode& q = m->nodes[i];
      const Node& node = nodes[i];
      const StateVector& zi = zb[i];
      q.parent = node.parent;
      q.Q.setZero();
      q.q.setZero();
      q.soft.clear();
      q.z_lower << -kInf, -kInf, -kInf, -kInf, -L.max_deceleration, -steer_max;
      q.z_upper << kInf, kInf, kInf, kInf, L.max_acceleration, steer_max;
      q.u_lower << -L.max_jerk, -L.max_steering_rate;
      q.u_upper << L.max_jerk, L.max_steering_rate;
      const double w = node.weight;
      if (has_children[i]) {
        q.R.setZero();
        q.R(0, 0) = 2 * w * W.jerk;
        q.R(1, 1) = 2 * w * W.steering_rate;
        q.r.setZero();
        cost += w * (W.jerk * ub[i][0] * ub[i][0] + W.steering_rate * ub[i][1] * ub[i][1]);
      } else {
        q.R.setIdentity();
        q.r.setZero();
      }
      if (i == 0) continue;
      // Dynamics linearised at the parent's iterate; zb[i] = f(zb[p], ub[p]).
      const int p = node.parent;
      Linearize(zb[p], ub[p], opt.dt_s, opt.geometry.wheelbase_m, &q.A, &q.B);
      q.c = zi - q.A * zb[p] - q.B * ub[p];
      // Cost.
      // The node lies at or beyond its parent along the path (v >= 0): its local search
      // starts no earlier than the parent's segment.
      hints[i] = std::max(hints[i], hints[p]);
      const ReferencePath::Point pr = ref.Project({zi[kX], zi[kY]}, &hints[i]);
      // The desired speed, capped on curves (ReferencePath::SpeedCap).
      const double v_ref = std::min(v_des, ref.SpeedCap(pr.s));
      const double dv = zi[kV] - v_ref;
      const double dpsi = WrapAngle(zi[kPsi] - pr.heading);
      cost += w * (W.speed * dv * dv + W.lateral * pr.lateral * pr.lateral +
                   W.heading * dpsi * dpsi + W.acceleration * zi[kA] * zi[kA] +
                   W.steering * zi[kDelta] * zi[kDelta]);
      q.Q(kV, kV) += 2 * w * W.speed;
      q.q(kV) -= 2 * w * W.speed * v_ref;
      const Eigen::Vector2d n(pr.normal.x, pr.normal.y);
      q.Q.block<2, 2>(kX, kX) += 2 * w * W.lateral * n * n.transpose();
      q.q.segment<2>(kX) -= 2 * w * W.lateral * (pr.normal.x * pr.point.x + pr.normal.y * pr.point.y) * n;
      q.Q(kPsi, kPsi) += 2 * w * W.heading;
      q.q(kPsi) -= 2 * w * W.heading * (zi[kPsi] - dpsi);
      q.Q(kA, kA) += 2 * w * W.acceleration;
      q.Q(kDelta, kDelta) += 2 * w * W.steering;
      // Tracking of the nominal's path (the ego's own forecast): its lateral offset, where
      // the node projects inside the path.
      if (W.nominal > 0 && nominal_path_of[i] >= 0) {
        const ReferencePath& path = nominal_paths[nominal_path_of[i]];
        const ReferencePath::Point pn = path.Project({zi[kX], zi[kY]}, &nominal_hint[i]);
        if (pn.s > 0.0 && pn.s < path.length()) {
          cost += w * W.nominal * pn.lateral * pn.lateral;
          const Eigen::Vector2d ne(pn.normal.x, pn.normal.y);
          q.Q.block<2, 2>(kX, kX) += 2 * w * W.nominal * ne * ne.transpose();
          q.q.segment<2>(kX) -= 2 * w * W.nominal * Dot(pn.normal, pn.point) * ne;
        }
      }
      // Soft rows; each adds its violation at the iterate to the merit.
      // The merit counts every violation; acceptance (max_violation) counts a row's violation
      // only beyond its `tolerated` part (0 but for the corridor rows, below).
      auto note = [&](double viol, RowKind kind, int agent, int mode, double tolerated = 0.0) {
        penalty += rho * viol;
        viol = std::max(0.0, viol - tolerated);
        if (viol > worst) {
          worst = viol;
          build_tag = {kind, agent, mode, node.step};
        }
      };
      auto add_row = [&](const StateRow& g, double h, RowKind kind, int agent = -1, int mode = -1,
                         double tolerated = 0.0) {
        q.soft.push_back({g, h, rho});
        note(std::max(0.0, g.dot(zi) - h), kind, agent, mode, tolerated);
      };
      // Speed 0 <= v <= max_speed: rows only within kSpeedRowBand of a bound (a single SQP
      // step does not move the speed of a node that far); the merit counts every violation.
      StateRow g = StateRow::Zero();
      if (zi[kV] > L.max_speed_mps - kSpeedRowBand) {
        g(kV) = 1.0;
        add_row(g, L.max_speed_mps, RowKind::kSpeed);
      } else {
        note(std::max(0.0, zi[kV] - L.max_speed_mps), RowKind::kSpeed, -1, -1);
      }
      if (zi[kV] < kSpeedRowBand) {
        g(kV) = -1.0;
        add_row(g, 0.0, RowKind::kSpeed);
      } else {
        note(std::max(0.0, -zi[kV]), RowKind::kSpeed, -1, -1);
      }
      // Comfort: braking beyond comfort_deceleration costs weights.comfort (a - a_c)^2 (a
      // one-sided quadratic, taken where the iterate is beyond it; a preference, never a
      // constraint, so it never makes a cycle fall back).
      if (opt.comfort_deceleration > 0 && W.comfort > 0 && zi[kA] < -opt.comfort_deceleration) {
        const double e = zi[kA] + opt.comfort_deceleration;
        cost += w * W.comfort * e * e;
        q.Q(kA, kA) += 2 * w * W.comfort;
        q.q(kA) += 2 * w * W.comfort * opt.comfort_deceleration;
      }
      // Ego corners: c_j(z) = (x, y) + R(psi) o_j, linearised in psi.
      const double cs = std::cos(zi[kPsi]), sn = std::sin(zi[kPsi]);
      std::array<Vec2, 4> ec, dc;
      std::array<StateRow, 4> gx, gy;
      std::array<Vec2, 4> p0;
      const Pose2 pose{{zi[kX], zi[kY]}, zi[kPsi]};
      for (int j = 0; j < 4; ++j) {
        const Vec2 o = ego_corners[j];
        ec[j] = pose.ToParent(o);
        dc[j] = {-sn * o.x - cs * o.y, cs * o.x - sn * o.y};  // d c_j / d psi
        gx[j] = StateRow::Zero();
        gx[j](kX) = 1.0;
        gx[j](kPsi) = dc[j].x;
        gy[j] = StateRow::Zero();
        gy[j](kY) = 1.0;
        gy[j](kPsi) = dc[j].y;
        p0[j] = {ec[j].x - gx[j].dot(zi), ec[j].y - gy[j].dot(zi)};
      }
      // Corridor: the left corners' lateral offset e(z) = n'(c(z) - p_ref) <= left - back-off,
      // the right corners' >= -(right - back-off).
      for (int j = 0; j < 4; ++j) {
        int hint = hints[i];
        const ReferencePath::Point pc = ref.Project(ec[j], &hint);
        const double back_off = opt.corridor_margin_m + opt.risk_beta * EgoLateralStd(static_cast<int>(i), pc.normal);
        // Acceptance tolerates the margin (a preference) on the root (t <= T_b: what is driven
        // before the next replans; the lane boundary less the ego's predicted back-off is the
        // limit) and the whole back-off after T_b (a contingency 1-5 s ahead is replanned
        // before it is driven: the lane boundary itself is the limit there, the back-off
        // shapes the optimum through the merit; docs/DEPARTURES.md).
        const double tolerated = node.step > nb ? back_off : opt.corridor_margin_m;
        const StateRow gl = pc.normal.x * gx[j] + pc.normal.y * gy[j];
        const double e0 = pc.lateral - gl.dot(zi);
        const double ds = std::max(0.0, pc.s - s_start);
        if (ego_corners[j].y > 0) {
          const double allowed = std::max(
              0.0, excess_left + swing_left - kCorridorRecoveryPerMetre * std::max(0.0, ds - s_swing_left));
          add_row(gl, pc.left - back_off - e0 + allowed, RowKind::kCorridor, -1, -1, tolerated);
        } else {
          const double allowed = std::max(
              0.0, excess_right + swing_right - kCorridorRecoveryPerMetre * std::max(0.0, ds - s_swing_right));
          add_row(-gl, pc.right - back_off + e0 + allowed, RowKind::kCorridor, -1, -1, tolerated);
        }
      }
      // Separating hyperplanes between the ego's box and each agent's box, per group of modes.
      // The normal A points from the agent's closest point to the ego's at the iterate; the
      // row for ego corner j: A c_j(z) >= max_i A corner_i + clearance + back-off. On a node
      // safe against several modes (the root), a mode whose normal is within ~8 deg of an
      // earlier row's joins that row (its bound becomes the larger of the two).
      const Vec2 centre{zi[kX], zi[kY]};
      const OrientedBox ego_box{centre, zi[kPsi], opt.geometry.length_m, opt.geometry.width_m};
      for (int a = 0; a < M; ++a) {
        if (!relevant[a]) continue;
        plane_buffer.clear();
        for (int k : ModesOf(static_cast<int>(i))) {
          const AgentBox& ab = Agent(a, k, node.step);
          if (Distance(centre, ab.box.center) - ego_reach - ab.reach - opt.clearance_m >
              opt.activation_distance_m)
            continue;
          if (!Responsible(zi, ab, node.step)) continue;
          const BoxSeparation sep = SeparateBoxes(ego_box, ab.box);
          if (sep.distance - opt.clearance_m > opt.activation_distance_m) continue;
          const Vec2 A = sep.normal;
          auto bound = [&](Vec2 nn) {
            const double var = nn.x * nn.x * ab.cov_xx + 2 * nn.x * nn.y * ab.cov_xy + nn.y * nn.y * ab.cov_yy;
            double mx = -kInf;
            for (const Vec2& c : ab.corners) mx = std::max(mx, Dot(nn, c));
            return mx + opt.clearance_m +
                   std::min(opt.risk_beta * std::sqrt(std::max(var, 0.0)), opt.max_back_off_m);
          };
          bool merged = false;
          for (Plane& pl : plane_buffer)
            if (Dot(pl.normal, A) > kMergeCosine) {
              const double b = bound(pl.normal);
              if (b > pl.bound) pl.bound = b, pl.mode = k;
              merged = true;
              break;
            }
          if (!merged) plane_buffer.push_back({A, bound(A), k});
        }
        // A (G_j z + p0_j) >= bound  <=>  -(A G_j) z <= A p0_j - bound, for the corners on
        // the agent's side (within 1 m of the nearest along A).
        for (const Plane& pl : plane_buffer) {
          double lo = kInf;
          for (int j = 0; j < 4; ++j) lo = std::min(lo, Dot(pl.normal, ec[j]));
          for (int j = 0; j < 4; ++j)
            if (Dot(pl.normal, ec[j]) <= lo + 1.0)
              add_row(-(pl.normal.x * gx[j] + pl.normal.y * gy[j]), Dot(pl.normal, p0[j]) - pl.bound,
                      RowKind::kCollision, a, pl.mode);
        }
      }
    }
    *max_viol = worst;
    *cost_out = cost;
    return cost + penalty;
  }

  // --- initial guesses -------------------------------------------------------------------
  // The previous plan can seed this cycle when the ego is where it put it, one replanning
  // period later (within 0.5 m and 0.5 m/s).
  bool WarmStartUsable(const EgoState& ego) const {
    if (!has_previous || previous_tree.root.size() < 2) return false;
    const double t = opt.replan_period_s;
    for (const TrajectoryPoint& p : previous_tree.root)
      if (std::abs(p.t - t) < 1e-6)
        return Distance({p.x, p.y}, {ego.x, ego.y}) < 0.5 && std::abs(p.v - ego.v) < 0.5;
    return false;
  }


  // Pure pursuit of the lane reference (or, with path >= 0, of that nominal path while it
  // lasts) at speed v_target.
  InputVector Controller(const StateVector& zi, double v_target, int* hint, int path = -1) const {
    const VehicleLimits& L = opt.limits;
    const ReferencePath::Point pr = ref.Project({zi[kX], zi[kY]}, hint);
    const double look = std::max(4.0, 1.2 * std::max(zi[kV], 0.0));
    Vec2 target = ref.PointAt(pr.s + look);
    if (path >= 0) {
      const ReferencePath& line = nominal_paths[path];
      int path_hint = 0;
      const double s = line.Project({zi[kX], zi[kY]}, &path_hint).s;
      if (s + look <= line.length()) target = line.PointAt(s + look);
    }
    const Vec2 d = target - Vec2{zi[kX], zi[kY]};
    const double alpha = WrapAngle(std::atan2(d.y, d.x) - zi[kPsi]);
    const double kappa = 2.0 * std::sin(alpha) / std::max(Norm(d), 1.0);
    const double steer = std::clamp(std::atan(kappa * opt.geometry.wheelbase_m), -steer_max,
                                    steer_max);
    const double a_des =
        std::clamp(0.8 * (v_target - zi[kV]), -L.max_deceleration, L.max_acceleration);
    InputVector ui;
    ui[0] = std::clamp((a_des - zi[kA]) / 0.4, -L.max_jerk, L.max_jerk);
    ui[1] = std::clamp((steer - zi[kDelta]) / 0.3, -L.max_steering_rate, L.max_steering_rate);
    return ui;
  }

  // Rolls the tracking controller out over the tree; the input at node i aims at speed
  // v_node[i], along the nominal paths when follow_nominal.
  void ControllerRollout(const std::vector<double>& v_node, bool follow_nominal,
                         std::vector<StateVector>* zo, std::vector<InputVector>* uo) {
    std::vector<int> h(nodes.size(), ego_segment);
    (*zo)[0] = z_init;
    for (size_t i = 0; i < nodes.size(); ++i) {
      if (i > 0) {
        const int p = nodes[i].parent;
        (*zo)[i] = Step((*zo)[p], (*uo)[p], opt.dt_s, opt.geometry.wheelbase_m);
        h[i] = h[p];
      }
      if (has_children[i]) {
        (*uo)[i] = Controller((*zo)[i], v_node[i], &h[i], follow_nominal ? nominal_path_of[i] : -1);
      } else {
        (*uo)[i].setZero();
      }
    }
  }

  // Smallest clearance (box gap less the clearance) of a single controller chain at target
  // speed v against `modes`, over the agents the ego is responsible for.
  double ChainClearance(double v, const std::vector<int>& modes) {
    StateVector zc = z_init;
    int h = ego_segment;
    double best = kInf;
    for (int n = 1; n <= N; ++n) {
      const InputVector uc = Controller(zc, v, &h);
      zc = Step(zc, uc, opt.dt_s, opt.geometry.wheelbase_m);
      for (int k : modes)
        for (int a = 0; a < M; ++a) {
          const AgentBox& ab = Agent(a, k, n);
          const double gap = Gap({zc[kX], zc[kY]}, zc[kPsi], ab, std::min(best, 1.0) + opt.clearance_m);
          if (gap - opt.clearance_m < best && Responsible(zc, ab, n)) best = gap - opt.clearance_m;
        }
    }
    return best;
  }

  // --- trajectories ----------------------------------------------------------------------
  TrajectoryPoint PointOf(int i) const {
    TrajectoryPoint p;
    p.t = nodes[i].step * opt.dt_s;
    p.x = z[i][kX] + origin.x;
    p.y = z[i][kY] + origin.y;
    p.v = z[i][kV];
    p.heading = WrapAngle(z[i][kPsi]);
    p.acceleration = z[i][kA];
    p.steering = z[i][kDelta];
    if (has_children[i]) {
      p.jerk = u[i][0];
      p.steering_rate = u[i][1];
    }
    return p;
  }

  TrajectoryTree MakeTree() const {
    TrajectoryTree tree;
    for (int i = 0; i <= nb; ++i) tree.root.push_back(PointOf(i));
    tree.branches.resize(branches.size());
    for (size_t b = 0; b < branches.size(); ++b) {
      tree.branches[b].modes = branches[b].modes;
      tree.branches[b].probability = branches[b].probability;
    }
    for (size_t i = nb + 1; i < nodes.size(); ++i)
      tree.branches[nodes[i].branch].states.push_back(PointOf(static_cast<int>(i)));
    return tree;
  }

  double CorridorMargin(const Trajectory& traj) const {  // against ref (built from the corridor)
    double worst = kInf;
    int hint = ego_segment;
    for (const TrajectoryPoint& p : traj) {
      const Pose2 pose{Vec2{p.x, p.y} - origin, p.heading};
      for (const Vec2& o : ego_corners) {
        const Vec2 ec = pose.ToParent(o);
        const ReferencePath::Point pr = ref.Project(ec, &hint);
        worst = std::min(worst, o.y > 0 ? pr.left - pr.lateral : pr.right + pr.lateral);
      }
    }
    return worst;
  }

  int BestBranch() const {
    int best = 0;
    for (size_t b = 1; b < branches.size(); ++b)
      if (branches[b].probability > branches[best].probability) best = static_cast<int>(b);
    return best;
  }

  // Checks a complete tree (root vs all modes, branch vs its own); fills margins.
  bool VerifyTree(const TrajectoryTree& tree, const JointForecast& f, ConstraintMargins* margins,
                  Blocker* failed) const {
    const double tb = nb * opt.dt_s;
    bool ok = true;
    auto note = [&](const SafetyReport& r) {
      if (r.collision_free || !failed->kind.empty()) return;
      failed->kind = "collision";
      failed->agent_id = f.agents[r.worst_agent].id;
      failed->mode = r.worst_mode;
      failed->t_s = r.worst_time_s;
      failed->amount = -r.min_clearance_m;
    };
    const SafetyReport root = SafetyCheck(tree.root, f, opt.geometry, {}, 0.0, tb, opt.responsibility);
    margins->collision_m = root.min_clearance_m;
    ok = ok && root.collision_free;
    note(root);
    margins->corridor_m = CorridorMargin(tree.root);
    margins->limits = LimitReport{};
    for (size_t b = 0; b < tree.branches.size(); ++b) {
      const Trajectory path = tree.Path(static_cast<int>(b));
      if (!tree.branches[b].modes.empty()) {
        const SafetyReport r = SafetyCheck(path, f, opt.geometry, tree.branches[b].modes,
                                           tb + 1e-6, kInf, opt.responsibility);
        margins->collision_m = std::min(margins->collision_m, r.min_clearance_m);
        ok = ok && r.collision_free;
        note(r);
      }
      margins->corridor_m = std::min(margins->corridor_m,
                                     CorridorMargin(tree.branches[b].states));
      const LimitReport lr = CheckLimits(path, opt.limits, opt.geometry, 1e-6);
      Merge(lr, &margins->limits);
      ok = ok && lr.within_limits;
      if (!lr.within_limits && failed->kind.empty()) {
        failed->kind = "limits";
        failed->detail = lr.first_violation;
      }
    }
    return ok;
  }

  static void Merge(const LimitReport& in, LimitReport* out) {
    out->within_limits = out->within_limits && in.within_limits;
    out->speed_margin = std::min(out->speed_margin, in.speed_margin);
    out->acceleration_margin = std::min(out->acceleration_margin, in.acceleration_margin);
    out->jerk_margin = std::min(out->jerk_margin, in.jerk_margin);
    out->steering_margin = std::min(out->steering_margin, in.steering_margin);
    out->steering_rate_margin = std::min(out->steering_rate_margin, in.steering_rate_margin);
    out->curvature_margin = std::min(out->curvature_margin, in.curvature_margin);
    if (out->first_violation.empty()) out->first_violation = in.first_violation;
  }

  // --- fallback --------------------------------------------------------------------------
  void Fallback(const PlanningProblem& problem, PlanStatus status, const std::string& why,
                PlanSummary* s) {
    const auto t0 = Clock::now();
    s->status = status;
    s->message = why;
    const JointForecast& f = problem.forecast;
    auto check = [&](const Trajectory& traj, ConstraintMargins* m) {
      const SafetyReport r = SafetyCheck(traj, f, opt.geometry, {}, 0.0, kInf, opt.responsibility);
      m->collision_m = r.min_clearance_m;
      m->corridor_m = CorridorMargin(traj);
      m->limits = CheckLimits(traj, opt.limits, opt.geometry, 1e-6);
      m->max_slack = max_violation;
      return r.collision_free && m->limits.within_limits;
    };
    Trajectory chosen;
    bool safe = false;
    // 1. The previous plan shifted by the replanning period, continued with braking.
    if (has_previous && previous.size() >= 2) {
      const double shift = opt.replan_period_s;
      Trajectory shifted;
      for (const TrajectoryPoint& p : previous)
        if (p.t >= shift - 1e-9) {
          TrajectoryPoint q = p;
          q.t -= shift;
          shifted.push_back(q);
        }
      const bool consistent =
          !shifted.empty() && std::abs(shifted[0].t) < 1e-6 &&
          Distance({shifted[0].x, shifted[0].y}, {problem.ego.x, problem.ego.y}) < 0.5 &&
          std::abs(shifted[0].v - problem.ego.v) < 0.5;
      if (consistent && shifted.size() >= 2) {
        const TrajectoryPoint& last = shifted.back();
        const int remaining = N - static_cast<int>(std::lround(last.t / opt.dt_s));
        if (remaining > 0) {
          EgoState e{last.x, last.y, last.v, last.heading, last.acceleration, last.steering};
          Trajectory tail = MaxBrakingAlongPath(e, problem.corridor.centerline, remaining,
                                                opt.dt_s, opt.limits, opt.geometry);
          shifted.back().jerk = tail[0].jerk;
          shifted.back().steering_rate = tail[0].steering_rate;
          for (size_t j = 1; j < tail.size(); ++j) {
            tail[j].t += last.t;
            shifted.push_back(tail[j]);
          }
        }
        ConstraintMargins m;
        if (check(shifted, &m)) {
          chosen = shifted;
          safe = true;
          s->margins = m;
          s->fallback = FallbackKind::kPreviousPlan;
        }
      }
    }
    // 2. Braking along the path within nuPlan's comfort bounds, when that passes the checks;
    // 3. else maximum braking.
    if (!safe) {
      VehicleLimits gentle = opt.limits;
      gentle.max_deceleration = std::min(opt.limits.max_deceleration, kComfortableDeceleration);
      gentle.max_jerk = std::min(opt.limits.max_jerk, kComfortableJerk);
      chosen = MaxBrakingAlongPath(problem.ego, problem.corridor.centerline, N, opt.dt_s, gentle,
                                   opt.geometry);
      ConstraintMargins m;
      safe = check(chosen, &m);
      s->margins = m;
      s->fallback = FallbackKind::kComfortableBraking;
    }
    if (!safe) {
      chosen = MaxBrakingAlongPath(problem.ego, problem.corridor.centerline, N, opt.dt_s,
                                   opt.limits, opt.geometry);
      ConstraintMargins m;
      safe = check(chosen, &m);
      s->margins = m;
      s->fallback = FallbackKind::kMaxBraking;
    }
    s->verified_safe = safe;
    s->execute = chosen;
    s->tree = TrajectoryTree{};
    TrajectoryTree::Branch rest;
    rest.modes = all_modes;
    rest.probability = 1.0;
    for (const TrajectoryPoint& p : chosen)
      (p.t <= nb * opt.dt_s + 1e-9 ? s->tree.root : rest.states).push_back(p);
    s->tree.branches.push_back(rest);
    previous_tree = s->tree;
    previous = chosen;
    has_previous = true;
    s->check_time_s += Since(t0);
  }

  // --- one cycle -------------------------------------------------------------------------
  // Plan's steps: Setup (frame, reference, forecast, mode tree, nominal), an initial guess
  // (WarmStart or ColdStart), RunSqp, then Finish (verification and the result). A Cycle holds
  // what they share.
  struct Cycle {
    Clock::time_point t_start;
    PlanSummary s;
    double merit = kInf, cost = 0.0;
  };
  enum class SqpEnd { kDone, kBudget, kSolverFailure };

  PlanSummary Plan(const PlanningProblem& problem) {
    Cycle c;
    c.t_start = Clock::now();
    std::string why;
    if (!problem.IsValid(&why)) throw ConfigError("problem", why);
    Setup(problem);
    c.s.num_modes_kept = static_cast<int>(branches.size());
    TreeQpBackend* backend = &tree_solver;
    if (opt.backend == QpBackendType::kIpopt) {
      if (!ipopt_solver) ipopt_solver = std::make_unique<IpoptQpSolver>(opt.ipopt_qp);
      backend = ipopt_solver.get();
    }
    // Initial guess. Warm (real-time iteration): the previous tree shifted by the replanning
    // period, whenever the ego is where that plan put it; it is the SQP's starting point even
    // when it is slightly infeasible (the new root reaches one step further, against every
    // mode; the horizon end is new), since the exact-penalty SQP repairs that in a step.
    // Cold: the best (by merit) of a mode-weighted nominal and a few perturbed candidates.
    bool warm = WarmStartUsable(problem.ego);
    PlanStatus status = PlanStatus::kIterationLimit;
    for (int attempt = 0;; ++attempt) {
      c.merit = kInf;
      if (warm) WarmStart(&c);
      else ColdStart(&c);
      if (attempt == 0) c.s.setup_time_s = Since(c.t_start);
      initial_guess = MakeTree();
      const SqpEnd end = RunSqp(problem, backend, warm, &c, &status);
      if (end == SqpEnd::kSolverFailure) return c.s;
      if (end == SqpEnd::kBudget) return BudgetFallback(problem, &c);
      // A warm start whose SQP ends infeasible (the shifted plan led it into a poor local
      // point, e.g. when an agent enters the horizon's end): once more from the cold
      // candidates, within the same cycle.
      if (warm && max_violation > opt.constraint_tolerance) {
        warm = false;
        c.s.warm_started = false;
        continue;
      }
      break;
    }
    if (OverBudget(c)) return BudgetFallback(problem, &c);
    return Finish(problem, status, &c);
  }

  // The cycle's fixed parts from the problem: the local frame at the ego, its initial state,
  // the reference path, the forecast's boxes and relevance, the branches, the tree, the nominal.
  void Setup(const PlanningProblem& problem) {
    const VehicleLimits& L = opt.limits;
    N = opt.horizon_steps;
    nb = static_cast<int>(std::lround(opt.branch_time_s / opt.dt_s));
    steer_max = SteeringBound(L, opt.geometry);
    ego_corners = OrientedBox{{0.0, 0.0}, 0.0, opt.geometry.length_m, opt.geometry.width_m}.Corners();
    ego_reach = 0.5 * std::hypot(opt.geometry.length_m, opt.geometry.width_m);
    origin = {problem.ego.x, problem.ego.y};
    v_des = std::clamp(problem.desired_speed_mps, 0.0, L.max_speed_mps);
    z_init = ToState(problem.ego);
    z_init[kX] = 0.0;
    z_init[kY] = 0.0;
    z_init[kV] = std::max(0.0, z_init[kV]);
    z_init[kA] = std::clamp(z_init[kA], -L.max_deceleration, L.max_acceleration);
    z_init[kDelta] = std::clamp(z_init[kDelta], -steer_max, steer_max);
    ref.Build(problem.corridor, origin, 1.0);
    ego_segment = 0;
    ref.ProjectNearest({0.0, 0.0}, &ego_segment);
    PrepareForecast(problem.forecast);
    SelectBranches(problem.forecast);
    BuildTree();
    PrepareNominal(problem.ego_forecast);
  }

  bool OverBudget(const Cycle& c) const {
    return (opt.time_budget_s > 0 && Since(c.t_start) > opt.time_budget_s) ||
           (opt.work_budget_qp_iterations > 0 && c.s.qp_iterations > opt.work_budget_qp_iterations);
  }
  PlanSummary BudgetFallback(const PlanningProblem& problem, Cycle* c) {
    PlanSummary& s = c->s;
    s.blocker = Blocker{};
    s.blocker.kind = "budget";
    char buf[120];
    std::snprintf(buf, sizeof(buf), "%d QP iterations, %.1f ms", s.qp_iterations, 1e3 * Since(c->t_start));
    s.blocker.detail = buf;
    Fallback(problem, PlanStatus::kFallbackTimeBudget, "SQP exceeded the budget", &s);
    s.total_time_s = Since(c->t_start);
    return s;
  }

  // Cold start: the nominal and its perturbations first (the ego's own forecast), then the
  // lane-based candidates; the best by merit becomes the iterate.
  void ColdStart(Cycle* cycle) {
    double& merit = cycle->merit;
    double& cost = cycle->cost;
    // Nominal and perturbations first (the ego's own forecast), then the lane-based ones.
    std::vector<std::vector<double>> speeds;
    if (ego_forecast) {
      speeds.push_back(nominal_speed);
      std::vector<double> half = nominal_speed;
      for (double& v : half) v *= 0.5;
      speeds.push_back(half);
    }
    std::vector<double> v_branch(branches.size(), v_des);
    for (size_t b = 0; b < branches.size(); ++b) {
      if (branches[b].modes.empty()) continue;
      v_branch[b] = 0.0;
      for (double frac : {1.0, 0.75, 0.5, 0.25})
        if (ChainClearance(frac * v_des, branches[b].modes) >= 0) {
          v_branch[b] = frac * v_des;
          break;
        }
    }
    double v_root = 0.0;
    for (size_t b = 0; b < branches.size(); ++b) v_root += branches[b].probability * v_branch[b];
    struct Candidate {
      double v_root;
      bool uniform;  // every branch at v_root
    };
    std::vector<Candidate> cands = {{v_root, false}};
    const Candidate extra[4] = {{v_des, true}, {0.0, true}, {0.5 * v_root, false},
                                {0.5 * (v_root + v_des), true}};
    for (int c = 0; c < opt.num_candidates; ++c) cands.push_back(extra[c]);
    for (const Candidate& c : cands) {
      std::vector<double> vn(nodes.size());
      for (size_t i = 0; i < nodes.size(); ++i)
        vn[i] = nodes[i].branch < 0 || c.uniform ? c.v_root : v_branch[nodes[i].branch];
      // A root node's children include the first node of every branch: the root target.
      speeds.push_back(std::move(vn));
    }
    for (size_t c = 0; c < speeds.size(); ++c) {
      // The nominal and its half-speed perturbation follow the nominal's paths.
      ControllerRollout(speeds[c], ego_forecast && c < 2, &z_try, &u_try);
      double viol, cost_try;
      const double mt = EvaluateTry(&viol, &cost_try);
      if (mt < merit) {
        merit = mt;
        cost = cost_try;
        AcceptTry(viol);
      }
    }
  }

  // Warm start: the previous tree shifted by the replanning period.
  void WarmStart(Cycle* c) {
    const VehicleLimits& L = opt.limits;
    double& merit = c->merit;
    double& cost = c->cost;
    PlanSummary& s = c->s;
    // The previous tree shifted by the replanning period: root from its root (then the
    // previous branch safest against all modes), branch b from the previous branch that
    // held b's first mode (else the most probable one).
    const int shift = static_cast<int>(std::lround(opt.replan_period_s / opt.dt_s));
    const int prev_root = static_cast<int>(previous_tree.root.size());
    int prev_best = 0;
    for (size_t b = 1; b < previous_tree.branches.size(); ++b)
      if (previous_tree.branches[b].probability > previous_tree.branches[prev_best].probability)
        prev_best = static_cast<int>(b);
    // The new root runs `shift` steps further than the old one, into one previous branch;
    // the root must be safe against every mode there, so continue it along the previous
    // branch with the largest clearance against all modes over those steps.
    int prev_root_branch = prev_best;
    if (M > 0 && previous_tree.branches.size() > 1) {
      double best_clearance = -kInf;
      for (size_t pb = 0; pb < previous_tree.branches.size(); ++pb) {
        const Trajectory& states = previous_tree.branches[pb].states;
        double clearance = kInf;
        for (int j = 0; j < shift && j < static_cast<int>(states.size()); ++j) {
          const int n = prev_root + j - shift;  // step in the new tree
          if (n < 0 || n > N) continue;
          const TrajectoryPoint& p = states[j];
          for (int k = 0; k < K; ++k)
            for (int a = 0; a < M; ++a)
              clearance = std::min(clearance, Gap(Vec2{p.x, p.y} - origin, p.heading,
                                                  Agent(a, k, n), std::min(clearance, 2.0)));
        }
        if (clearance > best_clearance + 1e-9) {
          best_clearance = clearance;
          prev_root_branch = static_cast<int>(pb);
        }
      }
    }
    std::vector<int> match(branches.size(), prev_best);
    for (size_t b = 0; b < branches.size(); ++b)
      for (size_t pb = 0; pb < previous_tree.branches.size() && !branches[b].modes.empty(); ++pb) {
        const auto& pm = previous_tree.branches[pb].modes;
        if (std::find(pm.begin(), pm.end(), branches[b].modes[0]) != pm.end()) match[b] = pb;
      }
    auto source = [&](int branch, int j) -> const TrajectoryPoint* {
      if (j < prev_root) return &previous_tree.root[j];
      if (previous_tree.branches.empty()) return nullptr;
      const Trajectory& states =
          previous_tree.branches[branch >= 0 ? match[branch] : prev_root_branch].states;
      return j - prev_root < static_cast<int>(states.size()) ? &states[j - prev_root] : nullptr;
    };
    // Track the shifted acceleration and steering (feed-forward inputs alone would drift:
    // the branch point moved one step later, so the first branch step is now shared).
    z_try[0] = z_init;
    for (size_t i = 0; i < nodes.size(); ++i) {
      if (i > 0) {
        const int p = nodes[i].parent;
        z_try[i] = Step(z_try[p], u_try[p], opt.dt_s, opt.geometry.wheelbase_m);
      }
      u_try[i] = InputVector::Zero();
      if (!has_children[i]) continue;
      // The children's branch (all children of a root node share the most probable one).
      const int child_branch = nodes[i].branch;
      const TrajectoryPoint* next = source(child_branch, nodes[i].step + shift + 1);
      const TrajectoryPoint* here = source(child_branch, nodes[i].step + shift);
      if (next && here) {
        // Feedback on the along-track, speed, lateral and heading errors to the reference.
        const StateVector& zi = z_try[i];
        const double c = std::cos(zi[kPsi]), sn = std::sin(zi[kPsi]);
        const Vec2 e = Vec2{here->x, here->y} - origin - Vec2{zi[kX], zi[kY]};
        const double along = e.x * c + e.y * sn, lateral = -e.x * sn + e.y * c;
        const double a_des =
            next->acceleration + 1.0 * (here->v - zi[kV]) + 0.5 * along;
        const double d_des = next->steering + 0.05 * lateral +
                             0.3 * WrapAngle(here->heading - zi[kPsi]);
        u_try[i][0] = std::clamp((a_des - zi[kA]) / opt.dt_s, -L.max_jerk, L.max_jerk);
        u_try[i][1] = std::clamp((d_des - zi[kDelta]) / opt.dt_s, -L.max_steering_rate,
                                 L.max_steering_rate);
      }
    }
    double viol, cost_try;
    const double mt = EvaluateTry(&viol, &cost_try);
    merit = mt;
    cost = cost_try;
    AcceptTry(viol);
    s.warm_started = true;
  }

  // SQP from the iterate: QP, backtracking line search on the merit of the nonlinear rollout,
  // until converged, the real-time-iteration stop of a warm cycle, the iteration limit, the
  // budget, or a solver failure (then the fallback is already in c->s).
  SqpEnd RunSqp(const PlanningProblem& problem, TreeQpBackend* backend, bool warm, Cycle* c,
                PlanStatus* status) {
    const VehicleLimits& L = opt.limits;
    double& merit = c->merit;
    double& cost = c->cost;
    PlanSummary& s = c->s;
    const auto t_start = c->t_start;
    *status = PlanStatus::kIterationLimit;
    for (int it = 0; it < opt.max_sqp_iterations; ++it) {
      qp_start.z = z;
      qp_start.u = u;
      const TreeQpSummary qs = backend->Solve(qp, &qp_sol, &qp_start);
      ++s.sqp_iterations;
      s.qp_iterations += qs.iterations;
      s.qp_time_s += qs.solve_time_s;
      if (qs.status == TreeQpStatus::kNumericalFailure || qp_sol.u.size() != nodes.size()) {
        s.total_time_s = Since(t_start);
        s.blocker.kind = "solver";
        s.blocker.detail = qs.BriefReport();
        Fallback(problem, PlanStatus::kFallbackSolverFailure,
                 std::string("QP solver: ") + qs.BriefReport(), &s);
        s.total_time_s = Since(t_start);
        return SqpEnd::kSolverFailure;
      }
      // Backtracking line search on the merit of the nonlinear rollout.
      double alpha = 1.0, step = 0.0, decrease = 0.0;
      bool accepted = false;
      for (int ls = 0; ls < 5 && !accepted; ++ls, alpha *= 0.5) {
        for (size_t i = 0; i < nodes.size(); ++i) u_try[i] = u[i] + alpha * (qp_sol.u[i] - u[i]);
        double viol, cost_try;
        const double mt = EvaluateTry(&viol, &cost_try);
        if (mt < merit - 1e-9 * std::abs(merit)) {
          decrease = (merit - mt) / std::max(std::abs(merit), 1e-9);
          step = 0.0;
          for (size_t i = 0; i < nodes.size(); ++i)
            if (has_children[i])
              step = std::max({step, std::abs(u_try[i][0] - u[i][0]) / L.max_jerk,
                               std::abs(u_try[i][1] - u[i][1]) / L.max_steering_rate});
          merit = mt;
          cost = cost_try;
          AcceptTry(viol);
          accepted = true;
        }
      }
      if (!accepted || step < opt.sqp_tolerance || decrease < opt.sqp_merit_tolerance) {
        *status = PlanStatus::kConverged;
        break;
      }
      // Real-time iteration: a warm-started cycle stops after its budget once the iterate
      // meets the constraints; the remaining convergence happens over the next cycles.
      if (warm && it + 1 >= opt.max_sqp_iterations_warm &&
          max_violation <= opt.constraint_tolerance)
        break;
      if (OverBudget(*c)) return SqpEnd::kBudget;
    }
    return SqpEnd::kDone;
  }

  // Verification (model feasibility, then the independent geometric and limit checks) and
  // the result: the plan, or the fallback with what blocked the plan.
  PlanSummary Finish(const PlanningProblem& problem, PlanStatus status, Cycle* c) {
    const double cost = c->cost;
    PlanSummary& s = c->s;
    const auto t_start = c->t_start;
    // Verification: model feasibility, then independent geometric and limit checks.
    const auto t_check = Clock::now();
    bool finite = true;
    for (size_t i = 0; i < nodes.size(); ++i) finite = finite && z[i].allFinite() && u[i].allFinite();
    if (!finite) {
      s.blocker.kind = "solver";
      s.blocker.detail = "non-finite iterate";
      Fallback(problem, PlanStatus::kFallbackSolverFailure, "non-finite iterate", &s);
      s.total_time_s = Since(t_start);
      return s;
    }
    TrajectoryTree tree = MakeTree();
    ConstraintMargins margins;
    Blocker failed_check;
    const bool checks = VerifyTree(tree, problem.forecast, &margins, &failed_check);
    margins.max_slack = max_violation;
    s.check_time_s = Since(t_check);
    if (max_violation > opt.constraint_tolerance || !checks) {
      char buf[200];
      std::snprintf(buf, sizeof(buf),
                    "no plan meets the constraints (max violation %.3g m, clearance %.3g m%s%s)",
                    max_violation, margins.collision_m,
                    margins.limits.first_violation.empty() ? "" : ", ",
                    margins.limits.first_violation.c_str());
      if (max_violation > opt.constraint_tolerance) {
        const RowTag& tag = worst_tag;
        s.blocker.kind = tag.kind == RowKind::kCollision ? "collision"
                         : tag.kind == RowKind::kCorridor ? "corridor"
                                                          : "speed";
        if (tag.agent >= 0) s.blocker.agent_id = problem.forecast.agents[tag.agent].id;
        s.blocker.mode = tag.mode;
        s.blocker.t_s = tag.step * opt.dt_s;
        s.blocker.amount = max_violation;
      } else {
        s.blocker = failed_check;
      }
      Fallback(problem, PlanStatus::kFallbackInfeasible, buf, &s);
      s.total_time_s = Since(t_start);
      return s;
    }
    s.status = status;
    s.fallback = FallbackKind::kNone;
    s.verified_safe = true;
    s.cost = cost;
    s.margins = margins;
    s.tree = std::move(tree);
    s.execute = s.tree.Path(BestBranch());
    previous_tree = s.tree;
    previous = s.execute;
    has_previous = true;
    s.total_time_s = Since(t_start);
    return s;
  }
};

SafetyReport ExecutedClearance(const PlanSummary& plan, const JointForecast& forecast,
                               const PlannerOptions& o) {
  const bool tree = !plan.used_fallback() && !plan.tree.branches.empty();
  const double tb = o.branch_time_s;
  SafetyReport r = SafetyCheck(plan.execute, forecast, o.geometry, {}, 0.0, tree ? tb : kInf,
                               o.responsibility);
  if (!tree) return r;
  // The executed branch is the most probable one (the first, on ties; Impl::BestBranch).
  const auto best = std::max_element(plan.tree.branches.begin(), plan.tree.branches.end(),
                                     [](const auto& a, const auto& b) { return a.probability < b.probability; });
  if (best->modes.empty()) return r;
  const SafetyReport b = SafetyCheck(plan.execute, forecast, o.geometry, best->modes, tb + 1e-6, kInf,
                                     o.responsibility);
  return b.min_clearance_m < r.min_clearance_m ? b : r;
}

Planner::Planner(PlannerOptions options) {
  std::string why;
  if (!options.IsValid(&why)) throw ConfigError("planner options", why);
  impl_ = std::make_unique<Impl>(options);
}
Planner::~Planner() = default;
Planner::Planner(Planner&&) noexcept = default;
Planner& Planner::operator=(Planner&&) noexcept = default;

PlanSummary Planner::Plan(const PlanningProblem& problem) { return impl_->Plan(problem); }
void Planner::Reset() {
  impl_->has_previous = false;
  impl_->previous.clear();
  impl_->previous_tree = TrajectoryTree{};
}
const PlannerOptions& Planner::options() const { return impl_->opt; }
const TreeQp& Planner::last_qp() const { return impl_->qp; }
const TrajectoryTree& Planner::last_initial_guess() const { return impl_->initial_guess; }

}  // namespace cogdrive::planner
