// Planner::Impl, part: Initial guesses (the previous tree shifted, the cold candidates,
// the tracking controller) and the SQP iterations with their backtracking line search.
#include "planner_impl.h"

namespace cogdrive::planner {

bool Planner::Impl::WarmStartUsable(const EgoState& ego) const {
  if (!has_previous || previous_tree.root.size() < 2) return false;
  const double t = opt.replan_period_s;
  for (const TrajectoryPoint& p : previous_tree.root)
    if (std::abs(p.t - t) < 1e-6)
      return Distance({p.x, p.y}, {ego.x, ego.y}) < 0.5 && std::abs(p.v - ego.v) < 0.5;
  return false;
}

InputVector Planner::Impl::Controller(const StateVector& zi, double v_target, int* hint, int path) const {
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
  // candidate_braking_comfort: the candidates brake within nuPlan's comfort bounds, as the
  // comfortable fallback does (deceleration and the jerk that sets it in); releasing the
  // brakes and speeding up keep the vehicle limits.
  const bool comfort = opt.candidate_braking_comfort;
  const double max_dec = comfort ? std::min(L.max_deceleration, kComfortableDeceleration) : L.max_deceleration;
  const double brake_jerk = comfort ? std::min(L.max_jerk, kComfortableJerk) : L.max_jerk;
  const double a_des = std::clamp(0.8 * (v_target - zi[kV]), -max_dec, L.max_acceleration);
  InputVector ui;
  ui[0] = std::clamp((a_des - zi[kA]) / 0.4, -brake_jerk, L.max_jerk);
  ui[1] = std::clamp((steer - zi[kDelta]) / 0.3, -L.max_steering_rate, L.max_steering_rate);
  return ui;
}

void Planner::Impl::ControllerRollout(const std::vector<double>& v_node, bool follow_nominal,
                                      int path_override, std::vector<StateVector>* zo,
                                      std::vector<InputVector>* uo, bool firm_stop) {
  std::vector<int> h(nodes.size(), ego_segment), child_span;
  if (firm_stop) {
    child_span.assign(nodes.size(), 1);
    for (size_t i = 1; i < nodes.size(); ++i) child_span[nodes[i].parent] = nodes[i].span;
  }
  (*zo)[0] = z_init;
  for (size_t i = 0; i < nodes.size(); ++i) {
    if (i > 0) {
      const int p = nodes[i].parent;
      (*zo)[i] = StepSpan((*zo)[p], (*uo)[p], nodes[i].span);
      h[i] = h[p];
    }
    if (has_children[i]) {
      const int path = path_override >= 0 ? path_override : follow_nominal ? nominal_path_of[i] : -1;
      (*uo)[i] = Controller((*zo)[i], firm_stop ? 0.0 : v_node[i], &h[i], path);
      if (firm_stop) (*uo)[i][0] = StopJerk((*zo)[i], child_span[i] * opt.dt_s);
    } else {
      (*uo)[i].setZero();
    }
  }
}

double Planner::Impl::StopJerk(const StateVector& zi, double dt) const {
  const double b = opt.stop_deceleration_mps2, jerk = opt.stop_jerk_mps3;
  // Over the interval dt the speed goes to v_next. The acceleration then reached is the most
  // the stop allows from there: at most b; no more than a release at `jerk` can take back to
  // 0 by v = 0 (a release from a loses a^2 / 2 jerk + |a| dt / 2 of speed in steps of dt);
  // and never so low that the next step's speed would go below 0. Braking sets in at `jerk`;
  // a late release may use up to limits.max_jerk.
  const double v_next = zi[kV] + dt * zi[kA];
  const double v_pos = std::max(v_next, 0.0);
  const double a_release = jerk * (std::sqrt(0.25 * dt * dt + 2.0 * v_pos / jerk) - 0.5 * dt);
  const double a_target = std::max(-std::min(b, a_release), -v_next / dt);
  return std::clamp((a_target - zi[kA]) / dt, -jerk, opt.limits.max_jerk);
}

double Planner::Impl::ChainClearance(double v, const std::vector<int>& modes, int path) {
  StateVector zc = z_init;
  int h = ego_segment;
  double best = kInf;
  for (int n = 1; n <= N; ++n) {
    const InputVector uc = Controller(zc, v, &h, path);
    zc = Step(zc, uc, opt.dt_s, opt.geometry.wheelbase_m);
    const BoxFrame ego = EgoFrame({zc[kX], zc[kY]}, zc[kPsi]);
    for (int k : modes)
      for (int a = 0; a < M; ++a) {
        const double clearance = Agent(a, k, n).clearance;
        const double gap = Gap(ego, a, k, n, std::min(best, 1.0) + clearance);
        if (gap - clearance < best && Responsible(zc, ego.axes[0], Framed(a, k, n), n))
          best = gap - clearance;
      }
  }
  return best;
}

void Planner::Impl::ColdStart(Cycle* cycle) {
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
  auto node_speeds = [&](const Candidate& c) {
    std::vector<double> vn(nodes.size());
    for (size_t i = 0; i < nodes.size(); ++i)
      vn[i] = nodes[i].branch < 0 || c.uniform ? c.v_root : v_branch[nodes[i].branch];
    return vn;  // a root node's children include the first node of every branch: the root target
  };
  auto try_rollout = [&](const std::vector<double>& v_node, bool follow_nominal, int path) {
    ControllerRollout(v_node, follow_nominal, path, &z_try, &u_try);
    double viol, cost_try;
    const double mt = EvaluateTry(&viol, &cost_try);
    if (mt < merit) {
      merit = mt;
      cost = cost_try;
      AcceptTry(viol);
    }
  };
  // The nominal and its half-speed perturbation follow the nominal's paths; the lane-based
  // candidates the lane reference, and with a nudge also the nudge, where the fastest
  // fraction of v_des whose chain clears every mode is tried too.
  for (const std::vector<double>& v_node : speeds) try_rollout(v_node, true, -1);
  for (const Candidate& c : cands) try_rollout(node_speeds(c), false, -1);
  if (nudge_path < 0) return;
  for (const Candidate& c : cands) try_rollout(node_speeds(c), false, nudge_path);
  for (double frac : {1.0, 0.75, 0.5, 0.25})
    if (ChainClearance(frac * v_des, all_modes, nudge_path) >= 0) {
      try_rollout(node_speeds({frac * v_des, true}), false, nudge_path);
      break;
    }
}

void Planner::Impl::WarmStart(Cycle* c) {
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
        const BoxFrame ego = EgoFrame(Vec2{p.x, p.y} - origin, p.heading);
        for (int k = 0; k < K; ++k)
          for (int a = 0; a < M; ++a)
            clearance = std::min(clearance, Gap(ego, a, k, n, std::min(clearance, 2.0)));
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
      z_try[i] = StepSpan(z_try[p], u_try[p], nodes[i].span);
    }
    u_try[i] = InputVector::Zero();
    if (!has_children[i]) continue;
    // The children's branch (all children of a root node share the most probable one).
    const int child_branch = nodes[i].branch;
    const int span = child_span[i];  // the input is held that many steps
    const TrajectoryPoint* next = source(child_branch, nodes[i].step + shift + span);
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
      u_try[i][0] = std::clamp((a_des - zi[kA]) / (span * opt.dt_s), -L.max_jerk, L.max_jerk);
      u_try[i][1] = std::clamp((d_des - zi[kDelta]) / (span * opt.dt_s), -L.max_steering_rate,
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

Planner::Impl::SqpEnd Planner::Impl::RunSqp(const PlanningProblem& problem, TreeQpBackend* backend, bool warm, Cycle* c,
                                            PlanStatus* status) {
  double& merit = c->merit;
  double& cost = c->cost;
  PlanSummary& s = c->s;
  const auto t_start = c->t_start;
  *status = PlanStatus::kIterationLimit;
  for (int it = 0; it < opt.max_sqp_iterations; ++it) {
    qp_start.z = z;
    qp_start.u = u;
    const TreeQpSummary qs = backend->Solve(qp, &qp_sol, &qp_start);
    s.qp_rows = std::max(s.qp_rows, qp.NumSoftRows());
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
        step = InputChange(u_try);
        merit = mt;
        cost = cost_try;
        AcceptTry(viol);
        accepted = true;
      }
    }
    if (!accepted || step < opt.sqp_tolerance || decrease < opt.sqp_merit_tolerance) {
      // A first QP step that the line search refused whole is a stall at the start, not
      // convergence (unless the step itself was below sqp_tolerance).
      const bool stalled = !accepted && it == 0 && InputChange(qp_sol.u) >= opt.sqp_tolerance;
      *status = stalled ? PlanStatus::kStalled : PlanStatus::kConverged;
      break;
    }
    // Real-time iteration: a warm-started cycle stops after its budget once the iterate
    // meets the constraints; the remaining convergence happens over the next cycles.
    if (warm && it + 1 >= opt.max_sqp_iterations_warm &&
        max_violation <= opt.constraint_tolerance)
      break;
    // A warm start from a fallback (the ego is braking on it) that is still infeasible after
    // max_sqp_iterations_after_fallback gives up early: the cold candidates get the rest.
    if (warm && previous_fell_back && it + 1 >= opt.max_sqp_iterations_after_fallback &&
        max_violation > opt.constraint_tolerance)
      break;
    if (OverBudget(*c)) return SqpEnd::kBudget;
  }
  return SqpEnd::kDone;
}

}  // namespace cogdrive::planner
