#include "planner_impl.h"

namespace cogdrive::planner {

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
  if (!NonNegative(excess_jerk)) return Fail(why, "weights.excess_jerk: must be >= 0");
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
  if (branch_step < 1 || (horizon_steps - nb) % branch_step != 0)
    return Fail(why, "branch_step: must be >= 1 and divide the steps after branch_time_s (" +
                         std::to_string(horizon_steps - nb) + ")");
  if (!limits.IsValid(why) || !geometry.IsValid(why) || !weights.IsValid(why)) return false;
  if (!NonNegative(clearance_m) || !NonNegative(corridor_margin_m) || !NonNegative(risk_beta) ||
      !NonNegative(ego_lateral_std_m) || !NonNegative(ego_lateral_std_rate) ||
      !NonNegative(max_back_off_m) || !NonNegative(max_ego_lateral_std_m) ||
      !NonNegative(back_off_hold_s))
    return Fail(why, "clearance_m/corridor_margin_m/risk_beta/max_back_off_m/back_off_hold_s/*ego_lateral_std*: must be >= 0");
  if (!std::isfinite(vulnerable_clearance_m))
    return Fail(why, "vulnerable_clearance_m: must be finite (negative: clearance_m)");
  if (!NonNegative(responsibility.stopped_speed_mps) || !NonNegative(responsibility.moving_speed_mps))
    return Fail(why, "responsibility.*: must be >= 0");
  if (!Positive(responsibility.yield_deceleration_mps2) ||
      !NonNegative(responsibility.min_yielding_length_m))
    return Fail(why, "responsibility.yield_deceleration_mps2 / min_yielding_length_m: must be > 0 / >= 0");
  if (!Positive(activation_distance_m)) return Fail(why, "activation_distance_m: must be > 0");
  if (!NonNegative(relevance_margin_m)) return Fail(why, "relevance_margin_m: must be >= 0");
  if (!NonNegative(speed_ramp_deceleration)) return Fail(why, "speed_ramp_deceleration: must be >= 0");
  if (!NonNegative(speed_up_acceleration) || !NonNegative(speed_up_jerk))
    return Fail(why, "speed_up_acceleration/speed_up_jerk: must be >= 0 (0: a step to the desired speed)");
  if (!NonNegative(braking_onset_jerk)) return Fail(why, "braking_onset_jerk: must be >= 0 (0: off)");
  if (!NonNegative(follow.headway_s) || !NonNegative(follow.min_gap_m) || !NonNegative(follow.lateral_margin_m))
    return Fail(why, "follow.headway_s/min_gap_m/lateral_margin_m: must be >= 0");
  if (!Positive(follow.acceleration_mps2) || !Positive(follow.comfortable_deceleration_mps2))
    return Fail(why, "follow.acceleration_mps2/comfortable_deceleration_mps2: must be > 0");
  if (!NonNegative(comfortable_jerk)) return Fail(why, "comfortable_jerk: must be >= 0");
  if (!NonNegative(smooth_jerk_weight)) return Fail(why, "smooth_jerk_weight: must be >= 0 (0: off)");
  if (!NonNegative(smooth_max_lateral_acceleration))
    return Fail(why, "smooth_max_lateral_acceleration: must be >= 0 (0: only infeasibility retries)");
  if (!NonNegative(comfort_deceleration)) return Fail(why, "comfort_deceleration: must be >= 0");
  if (!(min_mode_probability >= 0 && min_mode_probability < 1))
    return Fail(why, "min_mode_probability: must be in [0, 1)");
  if (!NonNegative(merge_distance_m)) return Fail(why, "merge_distance_m: must be >= 0");
  if (max_branches < 1) return Fail(why, "max_branches: must be >= 1");
  if (max_sqp_iterations < 1) return Fail(why, "max_sqp_iterations: must be >= 1");
  if (max_sqp_iterations_warm < 1 || max_sqp_iterations_warm > max_sqp_iterations)
    return Fail(why, "max_sqp_iterations_warm: must be in [1, max_sqp_iterations]");
  if (max_sqp_iterations_after_fallback < 1 || max_sqp_iterations_after_fallback > max_sqp_iterations)
    return Fail(why, "max_sqp_iterations_after_fallback: must be in [1, max_sqp_iterations]");
  if (!Positive(sqp_tolerance)) return Fail(why, "sqp_tolerance: must be > 0");
  if (!NonNegative(sqp_merit_tolerance)) return Fail(why, "sqp_merit_tolerance: must be >= 0");
  if (!Positive(constraint_tolerance)) return Fail(why, "constraint_tolerance: must be > 0");
  if (!NonNegative(time_budget_s)) return Fail(why, "time_budget_s: must be >= 0 (0: no wall-clock budget)");
  if (work_budget_qp_iterations < 0)
    return Fail(why, "work_budget_qp_iterations: must be >= 0 (0: no work budget)");
  if (!(work_budget_evaluation_weight >= 0) || !std::isfinite(work_budget_evaluation_weight))
    return Fail(why, "work_budget_evaluation_weight: must be >= 0 (0: only QP iterations count)");
  if (num_candidates < 0 || num_candidates > 4) return Fail(why, "num_candidates: in [0, 4]");
  if (stall_retry_qp_iterations < 0) return Fail(why, "stall_retry_qp_iterations: must be >= 0");
  if (!NonNegative(nudge_reference_clearance_m)) return Fail(why, "nudge_reference_clearance_m: must be >= 0");
  if (!(stop_deceleration_mps2 > 0 && stop_deceleration_mps2 <= limits.max_deceleration))
    return Fail(why, "stop_deceleration_mps2: must be in (0, limits.max_deceleration]");
  if (!NonNegative(stop_slack_s)) return Fail(why, "stop_slack_s: must be >= 0 s");
  if (!(stop_jerk_mps3 > 0 && stop_jerk_mps3 <= limits.max_jerk))
    return Fail(why, "stop_jerk_mps3: must be in (0, limits.max_jerk]");
  if (!tree_qp.IsValid(why) || !ipopt_qp.IsValid(why)) return false;
  return true;
}

const char* ToString(PlanStatus status) {
  switch (status) {
    case PlanStatus::kConverged: return "converged";
    case PlanStatus::kIterationLimit: return "iteration_limit";
    case PlanStatus::kStalled: return "stalled";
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
    case FallbackKind::kIterate: return "iterate";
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
                "%s%s%s%s%s: %d SQP / %d QP iterations, %d branches, %.2f ms (QP %.2f ms), "
                "clearance %.2f m, corridor %.2f m, slack %.2g%s%s",
                ToString(status), planned_stop ? " (a planned stop)" : "", used_fallback() ? " (" : "",
                used_fallback() ? ToString(fallback) : "",
                used_fallback() ? (verified_safe ? ", verified safe)" : ", NOT verified safe)")
                                : "",
                sqp_iterations, qp_iterations, num_modes_kept, 1e3 * total_time_s,
                1e3 * qp_time_s, margins.collision_m, margins.corridor_m, margins.max_slack,
                message.empty() ? "" : "; ", message.c_str());
  std::string out = buf;
  for (size_t i = 0; i < excused_contacts.size(); ++i)
    out += (i == 0 ? "; contact made by " : ", ") + excused_contacts[i] + (i + 1 == excused_contacts.size() ? " (excused)" : "");
  return out;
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

std::string Blocker::DescribeLimit() const {
  if (kind.empty()) return "";
  char buf[200];
  if (kind == "collision")
    std::snprintf(buf, sizeof(buf), "collision with %s (mode %d) at %.1f s", agent_id.c_str(), mode, t_s);
  else
    std::snprintf(buf, sizeof(buf), "%s at %.1f s", kind.c_str(), t_s);
  return buf;
}

// ----------------------------------------------------------------------------- planner

// ----------------------------------------------------------------------------- one cycle

PlanSummary Planner::Impl::Plan(const PlanningProblem& problem) {
  Cycle c;
  c.t_start = Clock::now();
  evaluations = 0;
  std::string why;
  if (!problem.IsValid(&why)) throw ConfigError("problem", why);
  Setup(problem);
  c.s.num_modes_kept = static_cast<int>(branches.size());
  c.s.right_of_way = right_of_way;
  c.s.excused_contacts = contacts_excused;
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
  // After a last-resort stop (below) the next cycle starts cold: warm, the shifted stop is
  // feasible and would hold the ego there after the way is clear.
  bool warm = WarmStartUsable(problem.ego) && !previous_stopped;
  const bool warm_first = warm;
  previous_stopped = false;
  PlanStatus status = PlanStatus::kIterationLimit;
  // Jerk where it is needed (smooth_jerk_weight): the smooth solve first; one that ends
  // infeasible, or turning harder than smooth_max_lateral_acceleration, is solved again with
  // weights.jerk from the same kind of start.
  jerk_weight = opt.smooth_jerk_weight > 0 ? opt.smooth_jerk_weight : opt.weights.jerk;
  for (int attempt = 0;; ++attempt) {
    c.merit = kInf;
    if (warm) WarmStart(&c);
    else ColdStart(&c);
    if (attempt == 0) c.s.setup_time_s = Since(c.t_start);
    initial_guess = MakeTree();
    const SqpEnd end = RunSqp(problem, backend, warm, &c, &status);
    if (end == SqpEnd::kSolverFailure) return c.s;
    // Out of budget: an iterate that meets the constraints is verified and driven like any
    // other (the SQP goes on from it next cycle); only an infeasible one falls back.
    if (end == SqpEnd::kBudget) break;
    if (jerk_weight != opt.weights.jerk &&
        (max_violation > opt.constraint_tolerance || TurnsTooHard())) {
      jerk_weight = opt.weights.jerk;
      warm = warm_first;
      c.s.warm_started = false;  // set again by a warm start
      c.s.sharp_retry = true;
      continue;
    }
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
  // A warm start that stalled (stall_retry_qp_iterations): once more from the cold
  // candidates, within a cap of QP iterations; the better feasible plan by merit is kept.
  if (opt.stall_retry_qp_iterations > 0 && c.s.warm_started && status == PlanStatus::kStalled &&
      max_violation <= opt.constraint_tolerance && !OverBudget(c) && !RetryStall(problem, backend, &c, &status))
    return c.s;
  // The last resort before a fallback (stop_candidate): a stop, planned. Where only a
  // standing ego is clear (the stopped-ego excuse after the branching time), the
  // speed-tracking candidates creep on into the conflict and none becomes feasible. From the
  // firm stop, the SQP plans the tree again with a speed reference of 0 (towards v_des it
  // would pull the stop into a creep, which is no longer excused); the result meets the
  // same rows and checks as any plan, stands still from stand_by_s on and, as a fallback
  // must, clears every mode over the whole horizon (VerifyTree), or the cycle falls back.
  double stand_by_s = kInf;  // kInf: no planned stop this cycle
  if (opt.stop_candidate && max_violation > opt.constraint_tolerance && !OverBudget(c)) {
    struct Stopping {
      bool& flag;
      ~Stopping() { flag = false; }
    } guard{stopping};
    stopping = true;
    ControllerRollout({}, false, -1, &z_try, &u_try, /*firm_stop=*/true);
    // The refined stop must stand still at most stop_slack_s after the firm stop does.
    stand_by_s = N * opt.dt_s;
    for (size_t i = 0; i < nodes.size(); ++i)
      if (z_try[i][kV] < opt.responsibility.stopped_speed_mps)
        stand_by_s = std::min(stand_by_s, nodes[i].step * opt.dt_s + opt.stop_slack_s);
    double viol, cost_try;
    c.merit = EvaluateTry(&viol, &cost_try);
    c.cost = cost_try;
    AcceptTry(viol);
    initial_guess = MakeTree();
    if (RunSqp(problem, backend, /*warm=*/false, &c, &status) == SqpEnd::kSolverFailure) return c.s;
  }
  if (OverBudget(c)) {
    c.s.budget_exhausted = true;
    if (max_violation > opt.constraint_tolerance) return BudgetFallback(problem, &c);
  }
  PlanSummary s = Finish(problem, status, &c, stand_by_s);
  if (stand_by_s < kInf && !s.used_fallback()) {
    s.planned_stop = true;
    previous_stopped = true;
  }
  return s;
}

bool Planner::Impl::RetryStall(const PlanningProblem& problem, TreeQpBackend* backend, Cycle* c,
                               PlanStatus* status) {
  // The warm plan as it stands, to go back to.
  struct Saved {
    std::vector<StateVector> z;
    std::vector<InputVector> u;
    TreeQp qp;
    std::vector<RowTag> row_tags;
    std::vector<int> hints, nominal_hint;
    TrajectoryTree initial_guess;
    double max_violation, merit, cost;
    RowTag worst_tag;
    PlanStatus status;
  } saved{z, u, qp, row_tags, hints, nominal_hint, initial_guess, max_violation, c->merit, c->cost, worst_tag, *status};
  c->merit = kInf;
  c->s.warm_started = false;
  c->qp_cap = c->s.qp_iterations + opt.stall_retry_qp_iterations;
  ColdStart(c);
  initial_guess = MakeTree();
  const SqpEnd end = RunSqp(problem, backend, /*warm=*/false, c, status);
  c->qp_cap = std::numeric_limits<int>::max();
  if (end == SqpEnd::kSolverFailure) return false;  // a solver failure, as in any solve
  if (max_violation <= opt.constraint_tolerance && c->merit < saved.merit) return true;
  z = std::move(saved.z);
  u = std::move(saved.u);
  qp = std::move(saved.qp);
  row_tags = std::move(saved.row_tags);
  hints = std::move(saved.hints);
  nominal_hint = std::move(saved.nominal_hint);
  initial_guess = std::move(saved.initial_guess);
  max_violation = saved.max_violation;
  c->merit = saved.merit;
  c->cost = saved.cost;
  worst_tag = saved.worst_tag;
  *status = saved.status;
  c->s.warm_started = true;
  return true;
}

bool Planner::Impl::TurnsTooHard() const {
  const double bound = opt.smooth_max_lateral_acceleration;
  if (!(bound > 0)) return false;
  // From node 1: node 0 is the ego's state, which no solve chooses.
  for (size_t i = 1; i < z.size(); ++i)
    if (z[i][kV] * z[i][kV] * std::abs(std::tan(z[i][kDelta])) > bound * opt.geometry.wheelbase_m) return true;
  return false;
}

void Planner::Impl::Setup(const PlanningProblem& problem) {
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
  ref.SetStart(ref.ProjectNearest({0.0, 0.0}, &ego_segment).s, z_init[kV]);
  PrepareCorridorStart();
  PrepareSpeedUp();
  // The ego's path strip: half its width plus the clearance either side of the route.
  right_of_way = YieldingModes(problem.forecast, problem.corridor.centerline,
                               0.5 * opt.geometry.width_m + opt.clearance_m,
                               {problem.ego.x, problem.ego.y}, opt.responsibility);
  ExcuseContacts(problem);
  PrepareForecast(problem.forecast);
  SelectBranches(problem.forecast);
  BuildTree();
  PrepareNominal(problem.ego_forecast);
  PrepareNudge(problem.forecast);
  PrepareFollow(problem.forecast);
}

// An agent already in contact with the ego cannot be kept clear of: held to it, every plan
// is infeasible and every fallback unverified for as long as the contact lasts (in log
// replay a logged follower drives on through the ego). When the contact is the agent's
// (blameless at its start, as the at-fault metric judges it), the ego is not held to that
// agent while the boxes overlap, nor while it stays behind within kContactReleaseM (a
// collider stopped right behind the ego keeps modes that nudge into it again). A contact the
// ego is to blame for stays a constraint (the fallback brakes).
void Planner::Impl::ExcuseContacts(const PlanningProblem& problem) {
  const JointForecast& f = problem.forecast;
  const std::vector<Contact> contact = Contacts(f, problem.ego, opt.geometry, opt.responsibility);
  std::vector<std::string> kept;
  for (size_t a = 0; a < f.agents.size(); ++a) {
    const Contact& c = contact[a];
    const std::string& id = f.agents[a].id;
    const bool before = std::find(contacts_excused.begin(), contacts_excused.end(), id) != contacts_excused.end();
    const bool lasts = c.clearance_m < 0.0 || (c.clearance_m < kContactReleaseM && c.behind);
    if (!(before ? lasts : c.blameless)) continue;
    right_of_way.ExcuseAgent(static_cast<int>(a));
    kept.push_back(id);
  }
  contacts_excused = std::move(kept);
}

SafetyReport ExecutedClearance(const PlanSummary& plan, const JointForecast& forecast,
                               const PlannerOptions& o) {
  const RightOfWay& row = plan.right_of_way;
  const bool tree = !plan.used_fallback() && !plan.tree.branches.empty();
  const double tb = o.branch_time_s;
  SafetyReport r = SafetyCheck(plan.execute, forecast, o.geometry, {}, 0.0, tree ? tb : kInf,
                               o.responsibility, &row);
  if (!tree) return r;
  // The executed branch is the most probable one (the first, on ties; Impl::BestBranch).
  const auto best = std::max_element(plan.tree.branches.begin(), plan.tree.branches.end(),
                                     [](const auto& a, const auto& b) { return a.probability < b.probability; });
  if (best->modes.empty()) return r;
  const SafetyReport b = SafetyCheck(plan.execute, forecast, o.geometry, best->modes, tb + 1e-6, kInf,
                                     o.responsibility, &row);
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
  impl_->previous_fell_back = false;
  impl_->previous_stopped = false;
  impl_->contacts_excused.clear();
  impl_->speed_up.clear();
  impl_->speed_up_accel.clear();
}
const PlannerOptions& Planner::options() const { return impl_->opt; }
const TreeQp& Planner::last_qp() const { return impl_->qp; }
const TrajectoryTree& Planner::last_initial_guess() const { return impl_->initial_guess; }

}  // namespace cogdrive::planner
