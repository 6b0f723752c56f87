// Planner::Impl, part: Verification of a tree, the fallback trajectories and the result of
// a cycle.
#include "planner_impl.h"

namespace cogdrive::planner {
namespace {

// fallback_brake_earlier: how long the previous plan is followed before braking, s, latest
// first (the most progress that passes).
constexpr double kBrakeEarlierS[] = {3.0, 2.0, 1.0};

// The path of a plan the ego drives (its points' positions, world frame, m), for braking
// along it: points closer than 5 cm to the last one kept are skipped, and the path goes on
// 30 m straight along the last heading (the braking controller looks ahead of where the plan
// ends). Empty when the plan covers less than 0.5 m: a standing ego brakes along the
// centreline as well.
Polyline BrakingPathOf(const Trajectory& plan) {
  constexpr double kMinSpacingM = 0.05, kMinLengthM = 0.5, kExtensionM = 30.0;
  Polyline path;
  double length = 0.0;
  for (const TrajectoryPoint& p : plan) {
    const Vec2 q{p.x, p.y};
    if (!path.empty()) {
      const double step = Distance(path.back(), q);
      if (step < kMinSpacingM) continue;
      length += step;
    }
    path.push_back(q);
  }
  if (length < kMinLengthM || path.size() < 2) return {};
  const Vec2 d = path.back() - path[path.size() - 2];
  path.push_back(path.back() + (kExtensionM / Norm(d)) * d);
  return path;
}

// `plan`'s points up to until_s (all of them for kInf), then braking at `limits` from the
// last kept point along `path` to `num_steps` steps after the plan's start (its jerk and
// steering rate set to the braking's first inputs). The plan alone when it reaches that far.
Trajectory FollowThenBrake(const Trajectory& plan, double until_s, const Polyline& path, int num_steps,
                           double dt, const VehicleLimits& limits, const EgoGeometry& geometry) {
  Trajectory out;
  for (const TrajectoryPoint& p : plan)
    if (p.t <= until_s + 1e-9) out.push_back(p);
  if (out.empty()) return out;
  const TrajectoryPoint& last = out.back();
  const int remaining = num_steps - static_cast<int>(std::lround(last.t / dt));
  if (remaining <= 0) return out;
  const EgoState e{last.x, last.y, last.v, last.heading, last.acceleration, last.steering};
  Trajectory tail = MaxBrakingAlongPath(e, path, remaining, dt, limits, geometry);
  const double t0 = last.t;
  out.back().jerk = tail[0].jerk;
  out.back().steering_rate = tail[0].steering_rate;
  for (size_t j = 1; j < tail.size(); ++j) {
    tail[j].t += t0;
    out.push_back(tail[j]);
  }
  return out;
}

}  // namespace

double Planner::Impl::CorridorMargin(const Trajectory& traj) const {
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

bool Planner::Impl::VerifyTree(const TrajectoryTree& tree, const JointForecast& f, ConstraintMargins* margins,
                               Blocker* failed, double stand_by_s) const {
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
  const SafetyReport root = SafetyCheck(tree.root, f, opt.geometry, {}, 0.0, tb, opt.responsibility, &right_of_way);
  margins->collision_m = root.min_clearance_m;
  ok = ok && root.collision_free;
  note(root);
  margins->corridor_m = CorridorMargin(tree.root);
  margins->limits = LimitReport{};
  for (size_t b = 0; b < tree.branches.size(); ++b) {
    const Trajectory path = tree.Path(static_cast<int>(b));
    if (!tree.branches[b].modes.empty()) {
      const SafetyReport r = SafetyCheck(path, f, opt.geometry, tree.branches[b].modes,
                                         tb + 1e-6, kInf, opt.responsibility, &right_of_way);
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
    if (!(stand_by_s < kInf)) continue;
    // A planned stop is also checked as a fallback is, every mode over the whole horizon,
    // and it must stop: standing (under the stopped-ego speed) from stand_by_s on, since a
    // stop that levels off into a creep is not excused as a standing ego is.
    const SafetyReport all = SafetyCheck(path, f, opt.geometry, {}, 0.0, kInf, opt.responsibility, &right_of_way);
    margins->collision_m = std::min(margins->collision_m, all.min_clearance_m);
    ok = ok && all.collision_free;
    note(all);
    for (const TrajectoryPoint& p : path) {
      if (p.t < stand_by_s - 1e-9 || p.v < opt.responsibility.stopped_speed_mps) continue;
      ok = false;
      if (failed->kind.empty()) {  // "speed at T s by X m/s": still moving then, over the excuse's speed
        failed->kind = "speed";
        failed->t_s = p.t;
        failed->amount = p.v - opt.responsibility.stopped_speed_mps;
      }
      break;
    }
  }
  return ok;
}

void Planner::Impl::Merge(const LimitReport& in, LimitReport* out) {
  out->within_limits = out->within_limits && in.within_limits;
  out->speed_margin = std::min(out->speed_margin, in.speed_margin);
  out->acceleration_margin = std::min(out->acceleration_margin, in.acceleration_margin);
  out->jerk_margin = std::min(out->jerk_margin, in.jerk_margin);
  out->steering_margin = std::min(out->steering_margin, in.steering_margin);
  out->steering_rate_margin = std::min(out->steering_rate_margin, in.steering_rate_margin);
  out->curvature_margin = std::min(out->curvature_margin, in.curvature_margin);
  if (out->first_violation.empty()) out->first_violation = in.first_violation;
}

void Planner::Impl::Fallback(const PlanningProblem& problem, PlanStatus status, const std::string& why,
                             PlanSummary* s) {
  const auto t0 = Clock::now();
  s->status = status;
  s->message = why;
  const JointForecast& f = problem.forecast;
  auto check = [&](const Trajectory& traj, ConstraintMargins* m) {
    const SafetyReport r = SafetyCheck(traj, f, opt.geometry, {}, 0.0, kInf, opt.responsibility, &right_of_way);
    m->collision_m = r.min_clearance_m;
    m->corridor_m = CorridorMargin(traj);
    m->limits = CheckLimits(traj, opt.limits, opt.geometry, 1e-6);
    m->max_slack = max_violation;
    return r.collision_free && m->limits.within_limits;
  };
  Trajectory chosen;
  bool safe = false;
  // Every candidate that failed its check, for the least risky choice among them.
  struct Failed {
    Trajectory traj;
    ConstraintMargins margins;
    FallbackKind kind;
  };
  std::vector<Failed> failed;
  // A candidate before braking: driven when it passes the check, else kept for the choice.
  // least_risk: a candidate that fails is kept for the least risky choice below (maximum
  // braking along the centreline is that choice's baseline, not a candidate). *margins (when
  // given) receives the candidate's margins.
  auto consider = [&](const Trajectory& traj, FallbackKind kind, bool least_risk = true,
                      ConstraintMargins* margins = nullptr) {
    ConstraintMargins m;
    const bool passed = check(traj, &m);
    if (margins) *margins = m;
    if (passed) {
      chosen = traj;
      safe = true;
      s->margins = m;
      s->fallback = kind;
    } else if (least_risk && opt.fallback_least_risk && m.limits.within_limits) {
      failed.push_back({traj, m, kind});
    }
  };
  // The previous plan's path, when the ego is on that plan (fallback_brake_along_plan,
  // fallback_brake_earlier): the brakings along it are tried after those along the
  // centreline (3 and 4 below), and the previous plan itself (fallback_brake_earlier) with
  // its braking set in earlier (5).
  Polyline previous_path;
  Trajectory previous_plan;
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
    // The plant follows the plan's accelerations, so a plan that comes to rest stops the ego
    // only if the ego is as slow as the plan: a plant 0.1 m/s faster than a standing plan
    // creeps on at 0.1 m/s, cycle after cycle, into whatever stands ahead. Such a plan is
    // not continued; the braking below stops the ego where it is.
    const bool comes_to_rest = std::any_of(shifted.begin(), shifted.end(), [this](const TrajectoryPoint& p) {
      return p.v < opt.responsibility.stopped_speed_mps;
    });
    const double speed_tolerance = comes_to_rest ? opt.responsibility.stopped_speed_mps : 0.5;
    const bool consistent =
        !shifted.empty() && std::abs(shifted[0].t) < 1e-6 &&
        Distance({shifted[0].x, shifted[0].y}, {problem.ego.x, problem.ego.y}) < 0.5 &&
        std::abs(shifted[0].v - problem.ego.v) < speed_tolerance;
    if (consistent && shifted.size() >= 2) {
      if (opt.fallback_brake_along_plan || opt.fallback_brake_earlier) previous_path = BrakingPathOf(shifted);
      consider(FollowThenBrake(shifted, kInf, problem.corridor.centerline, N, opt.dt_s, opt.limits, opt.geometry),
               FallbackKind::kPreviousPlan);
      if (opt.fallback_brake_earlier) previous_plan = std::move(shifted);
    }
  }
  // 2. Out of budget: the iterate's most probable path (PlannerOptions::fallback_iterate).
  if (!safe && opt.fallback_iterate && status == PlanStatus::kFallbackTimeBudget && !nodes.empty() && IterateFinite())
    consider(MakeTree().Path(BestBranch()), FallbackKind::kIterate);
  // 3. Braking along the path within nuPlan's comfort bounds, when that passes the checks;
  // 4. else maximum braking. Along the corridor's centreline (shifted by the ego's offset)
  // first, then, when neither passes, along the previous plan's path (comfortable, then
  // maximum): only an ego that would otherwise brake unverified follows the plan's path, and
  // only a braking along it that passes its check (it does not join the least risky choice).
  VehicleLimits gentle = opt.limits;
  gentle.max_deceleration = std::min(opt.limits.max_deceleration, kComfortableDeceleration);
  gentle.max_jerk = std::min(opt.limits.max_jerk, kComfortableJerk);
  if (!safe)
    consider(MaxBrakingAlongPath(problem.ego, problem.corridor.centerline, N, opt.dt_s, gentle, opt.geometry),
             FallbackKind::kComfortableBraking);
  Trajectory max_braking;
  ConstraintMargins max_braking_margins;
  if (!safe) {
    max_braking = MaxBrakingAlongPath(problem.ego, problem.corridor.centerline, N, opt.dt_s, opt.limits, opt.geometry);
    consider(max_braking, FallbackKind::kMaxBraking, false, &max_braking_margins);
  }
  if (!safe && !previous_path.empty() && opt.fallback_brake_along_plan) {
    consider(MaxBrakingAlongPath(problem.ego, previous_path, N, opt.dt_s, gentle, opt.geometry),
             FallbackKind::kComfortableBraking, false);
    if (!safe)
      consider(MaxBrakingAlongPath(problem.ego, previous_path, N, opt.dt_s, opt.limits, opt.geometry),
               FallbackKind::kMaxBraking, false);
  }
  // 5. The previous plan followed for kBrakeEarlierS, then braking along its path
  // (comfortable, then maximum): where its own end meets a mode (a lead car forecast slower
  // than a cycle ago) that an earlier braking stops short of. Driven only when it passes.
  if (!previous_path.empty() && !previous_plan.empty())
    for (const double until_s : kBrakeEarlierS)
      for (const VehicleLimits* lim : {&gentle, &opt.limits})
        if (!safe)
          consider(FollowThenBrake(previous_plan, until_s, previous_path, N, opt.dt_s, *lim, opt.geometry),
                   FallbackKind::kPreviousPlan, false);
  if (!safe) {  // none passed: maximum braking along the centreline, or the least risky
    chosen = max_braking;
    s->margins = max_braking_margins;
    s->fallback = FallbackKind::kMaxBraking;
    // None passed: the least risky of those that failed (PlannerOptions::fallback_least_risk),
    // maximum braking on a tie.
    if (opt.fallback_least_risk && !failed.empty()) {
      auto risk_of = [&](const Trajectory& t) {
        return ExpectedCollisions(t, f, opt.geometry, opt.responsibility, &right_of_way);
      };
      CollisionRisk best = risk_of(chosen);
      for (const Failed& c : failed) {
        const CollisionRisk r = risk_of(c.traj);
        const bool fewer = r.expected_collisions < best.expected_collisions - 1e-9;
        const bool later = std::abs(r.expected_collisions - best.expected_collisions) <= 1e-9 &&
                           r.first_contact_s > best.first_contact_s + 1e-9;
        if (!fewer && !later) continue;
        best = r;
        chosen = c.traj;
        s->margins = c.margins;
        s->fallback = c.kind;
      }
    }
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
  previous_fell_back = true;
  s->check_time_s += Since(t0);
}

bool Planner::Impl::OverBudget(const Cycle& c) const {
  return c.s.qp_iterations > c.qp_cap || (opt.time_budget_s > 0 && Since(c.t_start) > opt.time_budget_s) ||
         (opt.work_budget_qp_iterations > 0 &&
          c.s.qp_iterations + opt.work_budget_evaluation_weight * evaluations > opt.work_budget_qp_iterations);
}

PlanSummary Planner::Impl::BudgetFallback(const PlanningProblem& problem, Cycle* c) {
  PlanSummary& s = c->s;
  s.blocker = Blocker{};
  s.blocker.kind = "budget";
  char buf[120];
  // The wall time only where a wall-clock budget was set: under the work budget alone the
  // detail (metrics.json, trace.csv) stays the same on any machine.
  if (opt.time_budget_s > 0)
    std::snprintf(buf, sizeof(buf), "%d QP iterations, %.1f ms", s.qp_iterations, 1e3 * Since(c->t_start));
  else
    std::snprintf(buf, sizeof(buf), "%d QP iterations", s.qp_iterations);
  s.blocker.detail = buf;
  Fallback(problem, PlanStatus::kFallbackTimeBudget, "SQP exceeded the budget", &s);
  s.total_time_s = Since(c->t_start);
  return s;
}

Blocker Planner::Impl::Limiter(const JointForecast& f) const {
  Blocker b;
  if (row_tags.size() != static_cast<size_t>(qp.NumSoftRows())) return b;  // no model of z
  size_t k = 0;
  int first_step = N + 1;
  double first_margin = kInf;
  for (size_t i = 0; i < qp.nodes.size(); ++i) {
    for (const SoftRow& row : qp.nodes[i].soft) {
      const RowTag& tag = row_tags[k++];
      if (tag.kind != RowKind::kCollision && tag.kind != RowKind::kCorridor) continue;
      const double margin = row.h - row.g.dot(z[i]);
      if (margin >= kLimiterMarginM) continue;
      if (tag.step < first_step || (tag.step == first_step && margin < first_margin)) {
        first_step = tag.step;
        first_margin = margin;
        b.kind = tag.kind == RowKind::kCollision ? "collision" : "corridor";
        b.agent_id = tag.agent >= 0 ? f.agents[tag.agent].id : std::string();
        b.mode = tag.mode;
        b.t_s = tag.step * opt.dt_s;
        b.amount = margin;
      }
    }
  }
  return b;
}

PlanSummary Planner::Impl::Finish(const PlanningProblem& problem, PlanStatus status, Cycle* c,
                                  double stand_by_s) {
  const double cost = c->cost;
  PlanSummary& s = c->s;
  const auto t_start = c->t_start;
  // Verification: model feasibility, then independent geometric and limit checks.
  const auto t_check = Clock::now();
  if (!IterateFinite()) {
    s.blocker.kind = "solver";
    s.blocker.detail = "non-finite iterate";
    Fallback(problem, PlanStatus::kFallbackSolverFailure, "non-finite iterate", &s);
    s.total_time_s = Since(t_start);
    return s;
  }
  TrajectoryTree tree = MakeTree();
  ConstraintMargins margins;
  Blocker failed_check;
  const bool checks = VerifyTree(tree, problem.forecast, &margins, &failed_check, stand_by_s);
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
  s.limiter = Limiter(problem.forecast);
  previous_tree = s.tree;
  previous = s.execute;
  has_previous = true;
  previous_fell_back = false;
  s.total_time_s = Since(t_start);
  return s;
}

}  // namespace cogdrive::planner
