// Planner on small constructed scenes (see scenes.h), for both QP backends where it matters.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>

#include "cogdrive/core/error.h"
#include "cogdrive/map/lane_graph.h"
#include "cogdrive/planner/planner.h"
#include "cogdrive/planner/safety.h"
#include "cogdrive/planner/testing/scenes.h"
#include "../src/reference_path.h"  // private: the planner's path projection

namespace cogdrive::planner {
namespace {

// Every dynamic limit at every step, recomputed here from the raw numbers.
void ExpectWithinLimits(const Trajectory& t, const PlannerOptions& o) {
  const VehicleLimits& L = o.limits;
  const double steer = SteeringBound(L, o.geometry);
  const double tol = 1e-6;
  for (size_t i = 0; i < t.size(); ++i) {
    const TrajectoryPoint& p = t[i];
    EXPECT_GE(p.v, -tol) << "t=" << p.t;
    EXPECT_LE(p.v, L.max_speed_mps + tol);
    EXPECT_LE(p.acceleration, L.max_acceleration + tol) << "t=" << p.t;
    EXPECT_GE(p.acceleration, -L.max_deceleration - tol) << "t=" << p.t;
    EXPECT_LE(std::abs(p.steering), steer + tol) << "t=" << p.t;
    EXPECT_LE(std::abs(std::tan(p.steering)) / o.geometry.wheelbase_m, L.max_curvature + tol);
    if (i + 1 < t.size()) {
      const double dt = t[i + 1].t - p.t;
      ASSERT_GT(dt, 0.0);
      EXPECT_LE(std::abs(t[i + 1].acceleration - p.acceleration) / dt, L.max_jerk + tol)
          << "t=" << p.t;
      EXPECT_LE(std::abs(t[i + 1].steering - p.steering) / dt, L.max_steering_rate + tol)
          << "t=" << p.t;
      EXPECT_LE(std::abs(p.jerk), L.max_jerk + tol);
      EXPECT_LE(std::abs(p.steering_rate), L.max_steering_rate + tol);
    }
  }
}

// Root safe against every mode; each branch safe against its own.
void ExpectTreeSafe(const PlanSummary& s, const PlanningProblem& problem,
                    const PlannerOptions& o) {
  const double tb = o.branch_time_s;
  const SafetyReport root = SafetyCheck(s.tree.root, problem.forecast, o.geometry, {}, 0.0, tb);
  EXPECT_TRUE(root.collision_free) << "root clearance " << root.min_clearance_m;
  for (const TrajectoryTree::Branch& b : s.tree.branches) {
    const SafetyReport r = SafetyCheck(b.states, problem.forecast, o.geometry, b.modes);
    EXPECT_TRUE(r.collision_free) << "branch clearance " << r.min_clearance_m;
    ASSERT_FALSE(b.states.empty());
    EXPECT_NEAR(b.states.back().t, o.horizon_steps * o.dt_s, 1e-9);
  }
  EXPECT_NEAR(s.tree.root.back().t, tb, 1e-9);
}

class PlannerBackendTest : public ::testing::TestWithParam<QpBackendType> {
 protected:
  PlannerOptions Options() const {
    PlannerOptions o;
    o.backend = GetParam();
    o.time_budget_s = 10.0;  // deterministic: no time-budget fallback in tests
    return o;
  }
};

TEST_P(PlannerBackendTest, CrossingYieldOrGo) {
  const PlanningProblem problem = CrossingScene();
  const PlannerOptions o = Options();
  Planner planner(o);
  const PlanSummary s = planner.Plan(problem);
  ASSERT_FALSE(s.used_fallback()) << s.BriefReport();
  EXPECT_TRUE(s.verified_safe);
  ASSERT_EQ(s.tree.branches.size(), 2u);
  ExpectTreeSafe(s, problem, o);
  // The "go" branch (mode 1) must let the crossing vehicle pass: it is behind the "yield"
  // branch at t = 3 s, when the vehicle occupies the ego lane.
  const TrajectoryTree::Branch* yield = nullptr;
  const TrajectoryTree::Branch* go = nullptr;
  for (const auto& b : s.tree.branches) (b.modes[0] == 0 ? yield : go) = &b;
  ASSERT_TRUE(yield && go);
  const int i3 = 30 - static_cast<int>(std::lround(o.branch_time_s / o.dt_s)) - 1;
  EXPECT_LT(go->states[i3].x, yield->states[i3].x - 2.0);
  EXPECT_LT(go->states[i3].x, 30.0 - 3.0);
  for (const auto& b : s.tree.branches) ExpectWithinLimits(s.tree.Path(&b - &s.tree.branches[0]), o);
  EXPECT_TRUE(AllFinite(s.execute));
  EXPECT_GE(s.margins.collision_m, 0.0);
  EXPECT_GE(s.margins.corridor_m, 0.0);
}

// branch_step 2: the branches' nodes every 0.2 s, each input held over its interval; the
// output tree is rolled out back to every 0.1 s step, so that the checks see every step.
TEST(Planner, ACoarserBranchGridHalvesTheBranchNodesAndKeepsEveryStep) {
  const PlanningProblem problem = CrossingScene();
  PlannerOptions o;
  o.time_budget_s = 10.0;
  o.branch_step = 2;
  Planner planner(o);
  const PlanSummary s = planner.Plan(problem);
  ASSERT_FALSE(s.used_fallback()) << s.BriefReport();
  EXPECT_TRUE(s.verified_safe);
  const int nb = static_cast<int>(std::lround(o.branch_time_s / o.dt_s)), N = o.horizon_steps;
  ASSERT_EQ(s.tree.branches.size(), 2u);
  EXPECT_EQ(planner.last_qp().nodes.size(), static_cast<size_t>(nb + 1 + 2 * (N - nb) / 2));
  ExpectTreeSafe(s, problem, o);
  for (size_t b = 0; b < s.tree.branches.size(); ++b) {
    const Trajectory& states = s.tree.branches[b].states;
    ASSERT_EQ(states.size(), static_cast<size_t>(N - nb));
    for (size_t j = 0; j < states.size(); ++j) EXPECT_NEAR(states[j].t, (nb + 1 + j) * o.dt_s, 1e-9);
    // The input is held over each 0.2 s interval: a node's input (its point's) is the one
    // of the step after it (the root's last node at 1.0 s, then the nodes at 1.2, 1.4, ...).
    EXPECT_EQ(states[0].jerk, s.tree.root.back().jerk);
    EXPECT_EQ(states[0].steering_rate, s.tree.root.back().steering_rate);
    for (size_t j = 1; j + 1 < states.size(); j += 2) {
      EXPECT_EQ(states[j].jerk, states[j + 1].jerk);
      EXPECT_EQ(states[j].steering_rate, states[j + 1].steering_rate);
    }
    ExpectWithinLimits(s.tree.Path(static_cast<int>(b)), o);
  }
  // The same decision as on the fine grid (CrossingYieldOrGo): the "go" branch lets the
  // crossing vehicle pass, behind the "yield" branch at t = 3 s.
  const TrajectoryTree::Branch* yield = nullptr;
  const TrajectoryTree::Branch* go = nullptr;
  for (const auto& b : s.tree.branches) (b.modes[0] == 0 ? yield : go) = &b;
  ASSERT_TRUE(yield && go);
  const int i3 = 30 - nb - 1;
  EXPECT_LT(go->states[i3].x, yield->states[i3].x - 2.0);
  EXPECT_LT(go->states[i3].x, 30.0 - 3.0);
  // The grid must divide the 40 steps after T_b.
  PlannerOptions bad = o;
  bad.branch_step = 3;
  std::string why;
  EXPECT_FALSE(bad.IsValid(&why));
  EXPECT_NE(why.find("branch_step"), std::string::npos) << why;
}

TEST_P(PlannerBackendTest, MergeAheadOrStay) {
  const PlanningProblem problem = MergeScene();
  const PlannerOptions o = Options();
  Planner planner(o);
  const PlanSummary s = planner.Plan(problem);
  ASSERT_FALSE(s.used_fallback()) << s.BriefReport();
  ASSERT_EQ(s.tree.branches.size(), 2u);
  ExpectTreeSafe(s, problem, o);
  for (size_t b = 0; b < s.tree.branches.size(); ++b)
    ExpectWithinLimits(s.tree.Path(static_cast<int>(b)), o);
  // In the merge-ahead branch the ego ends behind the merged vehicle.
  for (const auto& b : s.tree.branches)
    if (b.modes[0] == 0) {
      const ForecastState a = problem.forecast.At(0, 0, b.states.back().t);
      EXPECT_LT(b.states.back().x, a.x - 4.0);
    }
}

INSTANTIATE_TEST_SUITE_P(Backends, PlannerBackendTest,
                         ::testing::Values(QpBackendType::kTree, QpBackendType::kIpopt),
                         [](const auto& info) {
                           return info.param == QpBackendType::kTree ? "Tree" : "Ipopt";
                         });

TEST(Planner, BothBackendsReachTheSamePlan) {
  PlannerOptions a, b;
  a.time_budget_s = b.time_budget_s = 10.0;
  a.tree_qp.tolerance = 1e-10;
  b.backend = QpBackendType::kIpopt;
  const PlanningProblem problem = CrossingScene();
  const PlanSummary sa = Planner(a).Plan(problem);
  const PlanSummary sb = Planner(b).Plan(problem);
  ASSERT_EQ(sa.execute.size(), sb.execute.size());
  double worst = 0.0;
  for (size_t i = 0; i < sa.execute.size(); ++i)
    worst = std::max({worst, std::abs(sa.execute[i].x - sb.execute[i].x),
                      std::abs(sa.execute[i].y - sb.execute[i].y),
                      std::abs(sa.execute[i].v - sb.execute[i].v)});
  EXPECT_LT(worst, 1e-3);
}

TEST(Planner, InfeasibleSceneFallsBackToVerifiedBraking) {
  const PlanningProblem problem = BlockedScene();
  PlannerOptions o;
  o.time_budget_s = 10.0;
  Planner planner(o);
  const PlanSummary s = planner.Plan(problem);
  EXPECT_EQ(s.status, PlanStatus::kFallbackInfeasible) << s.BriefReport();
  EXPECT_EQ(s.fallback, FallbackKind::kMaxBraking);
  ASSERT_EQ(s.execute.size(), static_cast<size_t>(o.horizon_steps + 1));
  EXPECT_TRUE(AllFinite(s.execute));
  ExpectWithinLimits(s.execute, o);
  for (size_t i = 1; i < s.execute.size(); ++i)
    EXPECT_LE(s.execute[i].v, s.execute[i - 1].v + 1e-12);
  EXPECT_NEAR(s.execute.back().v, 0.0, 1e-9);
  // The obstacle cannot be avoided: the fallback was checked and says so.
  const SafetyReport r = SafetyCheck(s.execute, problem.forecast, o.geometry);
  EXPECT_EQ(s.verified_safe, r.collision_free);
  EXPECT_FALSE(s.verified_safe);
}

TEST(Planner, OutOfBudgetDrivesAnIterateThatMeetsTheConstraints) {
  PlannerOptions o;
  o.time_budget_s = 1e-9;  // no cycle can finish in time: the SQP stops after one step
  Planner planner(o);
  const PlanningProblem problem = CrossingScene();
  const PlanSummary s = planner.Plan(problem);
  EXPECT_TRUE(s.budget_exhausted);
  EXPECT_EQ(s.sqp_iterations, 1);
  EXPECT_EQ(s.status, PlanStatus::kIterationLimit) << s.BriefReport();
  EXPECT_FALSE(s.used_fallback());
  EXPECT_TRUE(s.verified_safe);
  EXPECT_TRUE(ExecutedClearance(s, problem.forecast, o).collision_free);
  ExpectWithinLimits(s.execute, o);
  // With the budget it needs, the same cycle is not out of budget.
  o.time_budget_s = 10.0;
  EXPECT_FALSE(Planner(o).Plan(problem).budget_exhausted);
}

// work_budget_evaluation_weight: a model build counts against the work budget too. A budget
// that the QP iterations alone stay within runs out once each build counts: the cycle stops
// after fewer SQP iterations. Weight 0 is the QP-only budget; a negative weight is refused.
TEST(Planner, TheWorkBudgetCanCountModelBuilds) {
  PlannerOptions o;
  o.time_budget_s = 0.0;
  const PlanningProblem problem = CrossingScene();
  o.work_budget_qp_iterations = 100000;
  const PlanSummary full = Planner(o).Plan(problem);
  ASSERT_FALSE(full.budget_exhausted);
  ASSERT_GE(full.sqp_iterations, 2);
  o.work_budget_qp_iterations = full.qp_iterations + 1;  // the QP iterations alone fit
  const PlanSummary qp_only = Planner(o).Plan(problem);
  EXPECT_FALSE(qp_only.budget_exhausted);
  EXPECT_EQ(qp_only.sqp_iterations, full.sqp_iterations);
  o.work_budget_evaluation_weight = 20.0;  // each model build now counts 20 iterations
  const PlanSummary counted = Planner(o).Plan(problem);
  EXPECT_TRUE(counted.budget_exhausted);
  EXPECT_LT(counted.sqp_iterations, full.sqp_iterations);
  o.work_budget_evaluation_weight = -1.0;
  EXPECT_THROW(Planner{o}, ConfigError);
}

// The next cycle of `first`'s plan s0, 0.1 s later: the ego where the plan put it but
// speed_offset m/s faster, and two parked cars flanking the plan 0.8 s ahead, 0.1 m from the
// ego's box on each side.
PlanningProblem FlankedAhead(const PlanningProblem& first, const PlanSummary& s0, const PlannerOptions& o,
                             double speed_offset) {
  PlanningProblem next = first;
  const TrajectoryPoint& p = s0.execute[1];
  next.ego = {p.x, p.y, p.v + speed_offset, p.heading, p.acceleration, p.steering};
  const TrajectoryPoint& q = s0.execute[9];
  for (double side : {-1.0, 1.0}) {
    AgentForecastTrack parked;
    parked.id = side < 0 ? "right" : "left";
    parked.length_m = 4.0;
    parked.width_m = 1.8;
    const double offset = 0.5 * o.geometry.width_m + 0.1 + 0.5 * parked.width_m;
    const double nx = -std::sin(q.heading), ny = std::cos(q.heading);
    const Polyline spot = {{q.x + side * offset * nx, q.y + side * offset * ny},
                           {q.x + side * offset * nx + std::cos(q.heading), q.y + side * offset * ny + std::sin(q.heading)}};
    for (int k = 0; k < 2; ++k)
      parked.modes.push_back(AgentAlongPath(spot, 0.0, 0.0, 0.0, 0.0, 50, 0.1, 0.1, 0.05, 0.0));
    next.forecast.agents.push_back(parked);
  }
  return next;
}

TEST(Planner, OutOfBudgetWithAnInfeasibleIterateFallsBackToTheShiftedPreviousPlan) {
  PlannerOptions o;
  o.time_budget_s = 1e-9;  // every cycle stops after one SQP step
  Planner planner(o);
  PlanningProblem first = CrossingScene();
  first.forecast.agents.clear();  // an open road
  const PlanSummary s0 = planner.Plan(first);
  ASSERT_FALSE(s0.used_fallback()) << s0.BriefReport();
  // Next cycle, 0.1 s later, the ego where the plan put it. Two parked cars flank the plan
  // 0.8 s ahead, too close to stop before, 0.1 m from the ego's box on each side: the rows'
  // clearance (0.3 m) cannot be met, but the boxes do not touch, so the previous
  // trajectory, shifted, passes the independent check and is reused.
  const PlanningProblem next = FlankedAhead(first, s0, o, 0.0);
  const PlanSummary s1 = planner.Plan(next);
  EXPECT_TRUE(s1.budget_exhausted);
  EXPECT_EQ(s1.status, PlanStatus::kFallbackTimeBudget) << s1.BriefReport();
  EXPECT_EQ(s1.blocker.kind, "budget");
  EXPECT_EQ(s1.fallback, FallbackKind::kPreviousPlan) << s1.BriefReport();
  EXPECT_TRUE(s1.verified_safe);
  EXPECT_TRUE(AllFinite(s1.execute));
  ASSERT_GE(s1.execute.size(), 2u);
  EXPECT_NEAR(s1.execute.back().t, o.horizon_steps * o.dt_s, 1e-9);
  EXPECT_TRUE(SafetyCheck(s1.execute, next.forecast, o.geometry).collision_free);
  ExpectWithinLimits(s1.execute, o);
}

// fallback_least_risk. Cycle 1 plans on an open road; cycle 2, 0.1 s later and out of budget
// (one SQP step), has a car crossing the lane at 15 m/s in three modes, each where one
// fallback puts the ego: mode 0 (p = 0.45) where maximum braking is in its last moving moment
// (v > 1 m/s), mode 1 (p = 0.45) the same for comfortable braking (nuPlan's 3.5 m/s^2,
// 4 m/s^3, as the fallback brakes), mode 2 (p = 0.1) where the previous plan is at 2.5 s. No
// fallback passes its check; the option drives the previous plan (expected collisions 0.1),
// where maximum braking (0.45) is driven without it.
TEST(Planner, TheLeastRiskyUnverifiedFallbackIsDriven) {
  PlannerOptions o;
  o.time_budget_s = 1e-9;  // every cycle stops after one SQP step
  PlanningProblem first = CrossingScene();
  first.forecast.agents.clear();  // an open road
  const PlanSummary s0 = Planner(o).Plan(first);
  ASSERT_FALSE(s0.used_fallback()) << s0.BriefReport();
  PlanningProblem next = first;
  const TrajectoryPoint& p = s0.execute[1];
  next.ego = {p.x, p.y, p.v, p.heading, p.acceleration, p.steering};
  VehicleLimits gentle = o.limits;
  gentle.max_deceleration = 3.5;
  gentle.max_jerk = 4.0;
  const Trajectory hard = MaxBrakingAlongPath(next.ego, next.corridor.centerline, o.horizon_steps, o.dt_s,
                                              o.limits, o.geometry);
  const Trajectory soft = MaxBrakingAlongPath(next.ego, next.corridor.centerline, o.horizon_steps, o.dt_s,
                                              gentle, o.geometry);
  Trajectory shifted(s0.execute.begin() + 1, s0.execute.end());  // the previous plan, 0.1 s on
  for (TrajectoryPoint& q : shifted) q.t -= o.dt_s;
  auto last_moving = [](const Trajectory& t) {
    size_t i = 0;
    while (i + 1 < t.size() && t[i + 1].v > 1.0) ++i;
    return t[i];
  };
  // A car whose centre crosses the lane at `at` at its time (its path along the lane's normal).
  auto crossing = [&](const TrajectoryPoint& at) {
    const double nx = -std::sin(at.heading), ny = std::cos(at.heading), v = 15.0;
    const Polyline path = {{at.x - v * at.t * nx, at.y - v * at.t * ny}, {at.x + 40.0 * nx, at.y + 40.0 * ny}};
    return AgentAlongPath(path, 0.0, v, 0.0, v, o.horizon_steps, o.dt_s, 0.0, 0.1, 0.0);
  };
  AgentForecastTrack car;
  car.id = "crossing";
  car.length_m = 4.5;
  car.width_m = 1.9;
  car.modes = {crossing(last_moving(hard)), crossing(last_moving(soft)), crossing(shifted[25])};
  next.forecast.agents = {car};
  next.forecast.mode_probabilities = {0.45, 0.45, 0.1};
  // Preconditions: each braking meets its own mode, the previous plan only mode 2.
  auto meets = [&](const Trajectory& t, int k) {
    return !SafetyCheck(t, next.forecast, o.geometry, {k}, 0.0, kInf, o.responsibility).collision_free;
  };
  ASSERT_TRUE(meets(hard, 0) && !meets(hard, 2));
  ASSERT_TRUE(meets(soft, 1) && !meets(soft, 2));
  ASSERT_TRUE(!meets(shifted, 0) && !meets(shifted, 1) && meets(shifted, 2));
  const double hard_risk = ExpectedCollisions(hard, next.forecast, o.geometry, o.responsibility).expected_collisions;
  for (bool least_risk : {false, true}) {
    o.fallback_least_risk = least_risk;
    Planner planner(o);
    ASSERT_FALSE(planner.Plan(first).used_fallback());
    const PlanSummary s1 = planner.Plan(next);
    ASSERT_TRUE(s1.used_fallback()) << s1.BriefReport();
    EXPECT_FALSE(s1.verified_safe) << s1.BriefReport();
    const CollisionRisk r = ExpectedCollisions(s1.execute, next.forecast, o.geometry, o.responsibility);
    ExpectWithinLimits(s1.execute, o);
    if (least_risk) {
      EXPECT_EQ(s1.fallback, FallbackKind::kPreviousPlan) << s1.BriefReport();
      EXPECT_NEAR(r.expected_collisions, 0.1, 1e-9);
    } else {
      EXPECT_EQ(s1.fallback, FallbackKind::kMaxBraking) << s1.BriefReport();
      EXPECT_NEAR(r.expected_collisions, hard_risk, 1e-12);
      EXPECT_GE(r.expected_collisions, 0.45 - 1e-9);
    }
  }
}

// An open straight lane along +x (no agents, from x = -10 to 300 m), lane_width_m wide, with
// desired speed v_des (m/s) and the ego as given.
PlanningProblem OpenLane(double lane_width_m, double v_des, const EgoState& ego) {
  PlanningProblem p;
  p.corridor = StraightCorridor(-10.0, 300.0, lane_width_m);
  p.desired_speed_mps = v_des;
  p.forecast.dt_s = 0.1;
  p.forecast.mode_probabilities = {1.0};
  p.ego = ego;
  return p;
}

// Fallback tests over two cycles: `first` planned with `o` (every cycle stops after one SQP
// step; the out-of-budget iterate is no candidate), then the problem 0.1 s later with the
// ego on that plan, which the test fills with agents.
PlannerOptions OneStepFallbackOptions() {
  PlannerOptions o;
  o.time_budget_s = 1e-9;
  o.fallback_iterate = false;
  return o;
}
struct TwoCycles {
  PlannerOptions o;
  PlanningProblem first, next;
  Trajectory shifted;    // the first cycle's plan, 0.1 s on
  Polyline plan_path;    // its points
  VehicleLimits gentle;  // nuPlan's comfort bounds, as the comfortable fallback brakes
  bool Clear(const Trajectory& t) const {
    return SafetyCheck(t, next.forecast, o.geometry, {}, 0.0, kInf, o.responsibility).collision_free;
  }
  // The second cycle of a planner with `options` whose first cycle planned `first`: a
  // fallback within the limits, verified exactly when `verified`.
  void SecondFallback(const PlannerOptions& options, bool verified, PlanSummary* s) const {
    Planner planner(options);
    ASSERT_FALSE(planner.Plan(first).used_fallback());
    *s = planner.Plan(next);
    ASSERT_TRUE(s->used_fallback()) << s->BriefReport();
    ExpectWithinLimits(s->execute, options);
    EXPECT_EQ(s->verified_safe, verified) << s->BriefReport();
  }
};
TwoCycles StartTwoCycles(const PlanningProblem& first, const PlannerOptions& o) {
  TwoCycles c{o, first, first, {}, {}, o.limits};
  const PlanSummary s0 = Planner(o).Plan(first);
  EXPECT_FALSE(s0.used_fallback()) << s0.BriefReport();
  const TrajectoryPoint& p = s0.execute[1];
  c.next.ego = {p.x, p.y, p.v, p.heading, p.acceleration, p.steering};
  c.shifted.assign(s0.execute.begin() + 1, s0.execute.end());
  for (TrajectoryPoint& q : c.shifted) q.t -= o.dt_s;
  for (const TrajectoryPoint& q : c.shifted) c.plan_path.push_back({q.x, q.y});
  c.gentle.max_deceleration = 3.5;
  c.gentle.max_jerk = 4.0;
  return c;
}

// fallback_brake_along_plan. Cycle 1: on an open 7 m lane the ego, 1.2 m left of the centre
// at 12 m/s and pointing 0.1 rad further left, plans its way back to the centre. Cycle 2,
// 0.1 s later and out of budget (one SQP step; the iterate is no candidate): a car crossing
// meets the previous plan at 3 s, and a bus stands at the lane's left edge from 17 m on (its
// right side 2.2 m left of the centre). Braking along the centreline shifted by the ego's
// offset, as the fallback steers, comfortable or maximum, runs into the bus while still
// moving; comfortable braking along the previous plan's path back to the centre stays clear.
// With the option that braking is driven, verified; without it, no fallback passes its check.
TEST(Planner, TheBrakingFallbackFollowsThePathTheEgoDrives) {
  auto options = [](bool along_plan) {
    PlannerOptions o = OneStepFallbackOptions();
    o.fallback_brake_along_plan = along_plan;
    o.fallback_brake_earlier = false;  // would pass here too: the plan followed, braked later
    return o;
  };
  const PlannerOptions on = options(true);
  TwoCycles c = StartTwoCycles(OpenLane(7.0, 12.0, {0.0, 1.2, 12.0, 0.1, 0.0, 0.0}), on);
  ASSERT_GT(c.shifted.size(), 30u);
  AgentForecastTrack bus;
  bus.id = "bus";
  bus.length_m = 12.0;
  bus.width_m = 2.5;
  const Polyline spot = {{17.0 + 0.5 * bus.length_m, 2.2 + 0.5 * bus.width_m},
                         {18.0 + 0.5 * bus.length_m, 2.2 + 0.5 * bus.width_m}};
  bus.modes = {AgentAlongPath(spot, 0.0, 0.0, 0.0, 0.0, on.horizon_steps, on.dt_s, 0.0, 0.05, 0.0)};
  const TrajectoryPoint& at = c.shifted[30];  // the previous plan at 3 s
  AgentForecastTrack crossing;
  crossing.id = "crossing";
  crossing.length_m = 4.5;
  crossing.width_m = 1.9;
  const double nx = -std::sin(at.heading), ny = std::cos(at.heading), v = 15.0;
  const Polyline across = {{at.x - v * at.t * nx, at.y - v * at.t * ny}, {at.x + 40.0 * nx, at.y + 40.0 * ny}};
  crossing.modes = {AgentAlongPath(across, 0.0, v, 0.0, v, on.horizon_steps, on.dt_s, 0.0, 0.1, 0.0)};
  c.next.forecast.agents = {bus, crossing};
  const Trajectory along = MaxBrakingAlongPath(c.next.ego, c.plan_path, on.horizon_steps, on.dt_s, c.gentle, on.geometry);
  // Preconditions: both brakings along the centreline meet the bus, the comfortable one along
  // the plan's path meets nothing; the previous plan meets the crossing car, not the bus.
  for (const VehicleLimits& l : {c.gentle, on.limits})
    ASSERT_FALSE(c.Clear(MaxBrakingAlongPath(c.next.ego, c.next.corridor.centerline, on.horizon_steps, on.dt_s, l, on.geometry)));
  ASSERT_TRUE(c.Clear(along));
  ASSERT_FALSE(c.Clear(c.shifted));
  c.next.forecast.agents = {bus};
  ASSERT_TRUE(c.Clear(c.shifted));
  c.next.forecast.agents = {bus, crossing};
  for (bool along_plan : {false, true}) {
    PlanSummary s1;
    ASSERT_NO_FATAL_FAILURE(c.SecondFallback(options(along_plan), along_plan, &s1));
    if (!along_plan) continue;
    EXPECT_EQ(s1.fallback, FallbackKind::kComfortableBraking) << s1.BriefReport();
    EXPECT_TRUE(c.Clear(s1.execute));
    ASSERT_EQ(s1.execute.size(), along.size());
    for (size_t i = 0; i < along.size(); ++i) {  // the braking along the plan's path
      EXPECT_NEAR(s1.execute[i].x, along[i].x, 1e-9);
      EXPECT_NEAR(s1.execute[i].y, along[i].y, 1e-9);
    }
  }
}

// fallback_brake_earlier. Cycle 1: on an open lane the ego plans 12 m/s straight ahead.
// Cycle 2, 0.1 s later and out of budget (one SQP step; the iterate is no candidate): a car
// stands where the previous plan is at 3.5 s (its box 0.5 m into the plan's), and two cars
// crossing meet every braking from now (comfortable or maximum, along the centreline or the
// plan's path) while it is still moving, where the plan has passed by then. Followed for
// 2 s and braked from there, the previous plan passes the crossing cars and stops short of
// the standing one.
TEST(Planner, TheFallbackBrakesEarlierAlongThePreviousPlan) {
  auto options = [](bool earlier) {
    PlannerOptions o = OneStepFallbackOptions();
    o.fallback_brake_earlier = earlier;
    return o;
  };
  const PlannerOptions on = options(true);
  TwoCycles c = StartTwoCycles(OpenLane(7.0, 12.0, {0.0, 0.0, 12.0, 0.0, 0.0, 0.0}), on);
  ASSERT_GT(c.shifted.size(), 35u);
  const TrajectoryPoint& at = c.shifted[35];  // the previous plan at 3.5 s
  AgentForecastTrack standing;
  standing.id = "standing";
  standing.length_m = 4.5;
  standing.width_m = 1.9;
  const double x_stand = at.x + on.geometry.length_m / 2 + standing.length_m / 2 - 0.5;
  standing.modes = {AgentAlongPath({{x_stand, 0.0}, {x_stand + 1.0, 0.0}}, 0.0, 0.0, 0.0, 0.0,
                                   on.horizon_steps, on.dt_s, 0.0, 0.05, 0.0)};
  // Two cars crossing at 15 m/s: at x = 17 m at 2 s (where maximum braking is still rolling)
  // and at x = 26.5 m at 3 s (comfortable braking).
  auto crossing_at = [&](const char* id, double x, double t) {
    AgentForecastTrack a;
    a.id = id;
    a.length_m = 4.5;
    a.width_m = 1.9;
    const double v = 15.0;
    a.modes = {AgentAlongPath({{x, -v * t}, {x, 40.0}}, 0.0, v, 0.0, v, on.horizon_steps, on.dt_s, 0.0, 0.05, 0.0)};
    return a;
  };
  const AgentForecastTrack crossing = crossing_at("crossing", 17.0, 2.0), later = crossing_at("later", 26.5, 3.0);
  c.next.forecast.agents = {standing, crossing, later};
  // Preconditions: every braking from now meets a crossing car; the previous plan meets
  // only the standing one.
  for (const Polyline* path : {&c.next.corridor.centerline, &c.plan_path})
    for (const VehicleLimits& l : {c.gentle, on.limits})
      ASSERT_FALSE(c.Clear(MaxBrakingAlongPath(c.next.ego, *path, on.horizon_steps, on.dt_s, l, on.geometry)));
  ASSERT_FALSE(c.Clear(c.shifted));
  c.next.forecast.agents = {crossing, later};
  ASSERT_TRUE(c.Clear(c.shifted));
  c.next.forecast.agents = {standing, crossing, later};
  for (bool earlier : {false, true}) {
    PlanSummary s1;
    ASSERT_NO_FATAL_FAILURE(c.SecondFallback(options(earlier), earlier, &s1));
    if (!earlier) continue;
    EXPECT_EQ(s1.fallback, FallbackKind::kPreviousPlan) << s1.BriefReport();
    EXPECT_TRUE(c.Clear(s1.execute));
    // The previous plan for the first 2 s, point for point; standing before the car.
    for (size_t i = 0; i <= 20; ++i) {
      EXPECT_NEAR(s1.execute[i].x, c.shifted[i].x, 1e-9);
      EXPECT_NEAR(s1.execute[i].v, c.shifted[i].v, 1e-9);
    }
    EXPECT_LT(s1.execute.back().v, 0.05);
    EXPECT_LT(s1.execute.back().x + on.geometry.length_m / 2, x_stand - standing.length_m / 2);
  }
}

// candidate_braking_comfort. An ego at 15 m/s on an open lane wants 5 m/s: every cold
// candidate brakes. Its initial guess (the best candidate) brakes at the vehicle limits by
// default, and within nuPlan's comfort bounds (3.5 m/s^2, braking set in at 4 m/s^3) with
// the option.
TEST(Planner, ComfortableCandidatesBrakeWithinTheComfortBounds) {
  const PlanningProblem p = OpenLane(3.5, 5.0, {0.0, 0.0, 15.0, 0.0, 0.0, 0.0});
  for (bool comfort : {false, true}) {
    PlannerOptions o;
    o.time_budget_s = 0.0;
    o.work_budget_qp_iterations = 2000;
    o.candidate_braking_comfort = comfort;
    Planner planner(o);
    const PlanSummary s = planner.Plan(p);
    ASSERT_FALSE(s.used_fallback()) << s.BriefReport();
    const TrajectoryTree& guess = planner.last_initial_guess();
    double min_a = kInf, min_jerk = kInf;
    for (size_t b = 0; b < guess.branches.size(); ++b) {
      const Trajectory path = guess.Path(static_cast<int>(b));
      for (size_t i = 0; i + 1 < path.size(); ++i) {
        min_a = std::min(min_a, path[i + 1].acceleration);
        min_jerk = std::min(min_jerk, (path[i + 1].acceleration - path[i].acceleration) / (path[i + 1].t - path[i].t));
      }
    }
    if (comfort) {
      EXPECT_GE(min_a, -3.5 - 1e-9) << "comfortable candidates";
      EXPECT_GE(min_jerk, -4.0 - 1e-9);
      EXPECT_LT(min_a, -3.0);  // they do brake, at the bound
    } else {
      EXPECT_LT(min_a, -3.5) << "the vehicle limits";
      EXPECT_LT(min_jerk, -4.0);
    }
  }
}

// fallback_iterate. As in the test above, two parked cars flank the plan 0.8 s ahead, 0.1 m
// from the ego's box on each side: the rows' clearance (0.3 m) cannot be met, so the cycle
// runs out of budget with an iterate that misses the rows. Here the ego is 0.6 m/s slower
// than the plan said, so the previous plan is not continued (it must match within 0.5 m/s).
// Without the option the ego brakes; with it, the iterate's own path passes the fallback's
// check (the boxes do not touch) and is driven.
TEST(Planner, OutOfBudgetTheIteratesPathIsAFallbackCandidate) {
  for (bool iterate : {false, true}) {
    PlannerOptions o;
    o.time_budget_s = 1e-9;  // every cycle stops after one SQP step
    o.fallback_iterate = iterate;
    Planner planner(o);
    PlanningProblem first = CrossingScene();
    first.forecast.agents.clear();  // an open road
    const PlanSummary s0 = planner.Plan(first);
    ASSERT_FALSE(s0.used_fallback()) << s0.BriefReport();
    const PlanningProblem next = FlankedAhead(first, s0, o, -0.6);
    const PlanSummary s1 = planner.Plan(next);
    EXPECT_EQ(s1.status, PlanStatus::kFallbackTimeBudget) << s1.BriefReport();
    EXPECT_TRUE(s1.verified_safe) << s1.BriefReport();
    EXPECT_EQ(s1.fallback, iterate ? FallbackKind::kIterate : FallbackKind::kComfortableBraking) << s1.BriefReport();
    EXPECT_TRUE(SafetyCheck(s1.execute, next.forecast, o.geometry).collision_free);
    ExpectWithinLimits(s1.execute, o);
    if (iterate) {  // it drives on between the cars, where braking would slow down
      EXPECT_GT(s1.execute.back().v, 1.0) << s1.BriefReport();
      EXPECT_NEAR(s1.execute.back().t, o.horizon_steps * o.dt_s, 1e-9);
    }
  }
}

// The blocked scene replanned on its own fallback, 0.1 s later: the warm start from the
// fallback is infeasible too, and gives up after max_sqp_iterations_after_fallback SQP
// iterations before the cold restart, instead of after max_sqp_iterations.
TEST(Planner, AWarmStartFromAFallbackGivesUpEarly) {
  auto second_cycle = [](int after_fallback) {
    PlannerOptions o;
    o.time_budget_s = 0.0;
    o.work_budget_qp_iterations = 2000;
    o.max_sqp_iterations_after_fallback = after_fallback;
    Planner planner(o);
    PlanningProblem q = BlockedScene();
    const PlanSummary s0 = planner.Plan(q);
    EXPECT_TRUE(s0.used_fallback());
    const TrajectoryPoint& n = s0.execute[1];
    q.ego = {n.x, n.y, n.v, n.heading, n.acceleration, n.steering};
    const PlanSummary s1 = planner.Plan(q);
    EXPECT_TRUE(s1.used_fallback()) << s1.BriefReport();
    return s1.sqp_iterations;
  };
  const PlannerOptions d;
  const int early = second_cycle(2), late = second_cycle(d.max_sqp_iterations);
  // Each warm attempt (the smooth solve's and, with smooth_jerk_weight, the sharp retry's)
  // gives up after 2 iterations; the cold restart may use all of its own, and so may the
  // last-resort stop (stop_candidate).
  const int warm_attempts = d.smooth_jerk_weight > 0 ? 2 : 1;
  const int last_attempts = d.stop_candidate ? 2 : 1;
  EXPECT_LE(early, 2 * warm_attempts + last_attempts * d.max_sqp_iterations);
  EXPECT_LT(early, late);
}

// Replans `cycles` times on a free road from speed v0 towards v_des, the ego moved to each
// plan's next state; *max_jerk: the largest executed |da/dt|. Returns the final speed.
double DriveFreeRoad(const PlannerOptions& o, double v0, double v_des, int cycles, double* max_jerk) {
  Planner planner(o);
  PlanningProblem q = OneAgentAhead(v0, -10, 400, "far", 4.5, 1.8, 300.0, 10.0);
  q.desired_speed_mps = v_des;
  *max_jerk = 0.0;
  for (int cycle = 0; cycle < cycles; ++cycle) {
    const PlanSummary s = planner.Plan(q);
    EXPECT_FALSE(s.used_fallback()) << s.BriefReport();
    const TrajectoryPoint& n = s.execute[1];
    *max_jerk = std::max(*max_jerk, std::abs(n.acceleration - q.ego.acceleration) / 0.1);
    q.ego = {n.x, n.y, n.v, n.heading, n.acceleration, n.steering};
  }
  return q.ego.v;
}

// A shaped start against the default's step: both driven on the free road from v0 towards
// v_des; the executed jerk and the final speed of each.
struct ShapedStart {
  double shaped_jerk = 0, step_jerk = 0, shaped_v = 0, step_v = 0;
};
ShapedStart CompareWithTheStep(void (*shape)(PlannerOptions*), double v0, double v_des, int cycles) {
  PlannerOptions step;
  step.time_budget_s = 0.0;
  step.work_budget_qp_iterations = 2000;
  step.smooth_jerk_weight = 0.0;  // the shapes are measured against the sharp solve's step
  PlannerOptions shaped = step;
  shape(&shaped);
  ShapedStart r;
  r.shaped_v = DriveFreeRoad(shaped, v0, v_des, cycles, &r.shaped_jerk);
  r.step_v = DriveFreeRoad(step, v0, v_des, cycles, &r.step_jerk);
  return r;
}

// A standstill start on a free road, replanned for 4 s: with the speed-up profile the
// executed jerk stays near speed_up_jerk and the ego still gets going; without it the step
// to the desired speed is met at the jerk limit.
TEST(Planner, TheSpeedUpProfileStartsGently) {
  const ShapedStart r = CompareWithTheStep([](PlannerOptions* o) { o->speed_up_jerk = 2.0; }, 0.0, 8.0, 40);
  EXPECT_LE(r.shaped_jerk, 3.0);  // 1.5 x speed_up_jerk: the QP trades a little
  EXPECT_GE(r.step_jerk, 7.9);
  EXPECT_GT(r.shaped_v, 5.0);
  EXPECT_GT(r.step_v, r.shaped_v);
}

// A start faster than desired (16 m/s for 10) on a free road, replanned for 3 s: the ramp
// down starts as a step in acceleration, met at the jerk limit; braking_onset_jerk eases
// into it.
TEST(Planner, ABrakingOnsetEasesIntoTheRampDown) {
  const ShapedStart r = CompareWithTheStep([](PlannerOptions* o) { o->braking_onset_jerk = 2.0; }, 16.0, 10.0, 30);
  EXPECT_LE(r.shaped_jerk, 3.0);  // 1.5 x braking_onset_jerk
  EXPECT_GE(r.step_jerk, 5.0);
  EXPECT_LT(r.shaped_v, 16.0 - 2.0);                      // it does slow down,
  EXPECT_NEAR(r.shaped_v, r.step_v, 1.0) << r.step_jerk;  // about as the step does after 3 s
}

TEST(Planner, ClosedLoopReplanIsWarmStarted) {
  PlannerOptions o;
  o.time_budget_s = 10.0;
  Planner planner(o);
  PlanningProblem problem = CrossingScene();
  for (int cycle = 0; cycle < 10; ++cycle) {
    const PlanSummary s = planner.Plan(problem);
    ASSERT_FALSE(s.used_fallback()) << "cycle " << cycle << ": " << s.BriefReport();
    if (cycle > 0) {
      EXPECT_TRUE(s.warm_started) << "cycle " << cycle;
    }
    const TrajectoryPoint& p = s.execute[1];
    problem = CrossingScene(50, 0.1 * (cycle + 1));
    problem.ego = {p.x, p.y, p.v, p.heading, p.acceleration, p.steering};
  }
}

// Closed loop on the crossing scene (the ego follows its plan, the forecast advances 0.1 s
// per cycle): warm-started cycles need fewer QP and SQP iterations than the same cycles
// planned from scratch.
TEST(Planner, WarmStartCutsIterations) {
  PlannerOptions o;
  o.time_budget_s = 10.0;
  Planner warm(o), cold(o);
  PlanningProblem problem = CrossingScene();
  int warm_qp = 0, cold_qp = 0, warm_sqp = 0, cold_sqp = 0;
  for (int cycle = 0; cycle < 8; ++cycle) {
    const PlanSummary w = warm.Plan(problem);
    cold.Reset();
    const PlanSummary c = cold.Plan(problem);
    ASSERT_FALSE(w.used_fallback()) << w.BriefReport();
    ASSERT_FALSE(c.used_fallback()) << c.BriefReport();
    EXPECT_FALSE(c.warm_started);
    if (cycle > 0) {
      EXPECT_TRUE(w.warm_started);
      warm_qp += w.qp_iterations;
      cold_qp += c.qp_iterations;
      warm_sqp += w.sqp_iterations;
      cold_sqp += c.sqp_iterations;
    }
    const TrajectoryPoint& p = w.execute[1];
    problem = CrossingScene(50, 0.1 * (cycle + 1));
    problem.ego = {p.x, p.y, p.v, p.heading, p.acceleration, p.steering};
  }
  EXPECT_LT(warm_qp, 0.8 * cold_qp) << warm_qp << " vs " << cold_qp;
  EXPECT_LT(warm_sqp, cold_sqp);
}

// The plan's inputs are the ones its states realise: a node's jerk and steering rate take its
// acceleration and steering to the next node's (within rounding), so the rollout clips them at
// the node's own state, not at an earlier iterate's. Closed loop on the crossing scene, the
// benchmark scene and a car standing 22 m ahead of an ego at 12 m/s (braking at the limits).
TEST(Planner, TheInputsAreTheOnesTheStatesRealise) {
  PlannerOptions o;
  o.time_budget_s = 10.0;
  int pairs = 0, clipped = 0;
  auto check = [&](const Trajectory& path, const std::string& where) {
    for (size_t k = 0; k + 1 < path.size(); ++k) {
      const TrajectoryPoint &a = path[k], &b = path[k + 1];
      const double dt = b.t - a.t;
      ASSERT_NEAR(b.acceleration, a.acceleration + dt * a.jerk, 1e-9) << where << " t " << a.t;
      ASSERT_NEAR(b.steering, a.steering + dt * a.steering_rate, 1e-9) << where << " t " << a.t;
      ++pairs;
      clipped += std::abs(a.jerk) >= o.limits.max_jerk - 1e-9 || b.acceleration <= -o.limits.max_deceleration + 1e-6;
    }
  };
  auto scene_at = [](int scene, double t) {
    if (scene == 0) return CrossingScene(50, t);
    if (scene == 1) return BenchmarkScene(6, 50, t);
    return OneAgentAhead(12.0, -10.0, 200.0, "standing", 4.5, 1.8, 22.0, 0.0);
  };
  for (int scene = 0; scene < 3; ++scene) {
    Planner planner(o);
    PlanningProblem problem = scene_at(scene, 0.0);
    for (int cycle = 0; cycle < 12; ++cycle) {
      const PlanSummary s = planner.Plan(problem);
      if (!s.used_fallback())
        for (size_t b = 0; b < s.tree.branches.size(); ++b)
          check(s.tree.Path(static_cast<int>(b)), "scene " + std::to_string(scene) + " cycle " + std::to_string(cycle));
      const TrajectoryPoint& p = s.execute[1];
      problem = scene_at(scene, 0.1 * (cycle + 1));
      problem.ego = {p.x, p.y, p.v, p.heading, p.acceleration, p.steering};
    }
  }
  EXPECT_GT(pairs, 1000);
  EXPECT_GT(clipped, 0);  // some inputs were at a limit
}

TEST(Planner, EveryLimitHoldsOnTheBenchmarkScene) {
  PlannerOptions o;
  o.time_budget_s = 10.0;
  o.max_branches = 6;  // the paper's tree: one branch per mode
  const PlanningProblem problem = BenchmarkScene(6, 50);
  Planner planner(o);
  const PlanSummary s = planner.Plan(problem);
  ASSERT_FALSE(s.used_fallback()) << s.BriefReport();
  EXPECT_EQ(s.num_modes_kept, 6);
  ExpectTreeSafe(s, problem, o);
  for (size_t b = 0; b < s.tree.branches.size(); ++b)
    ExpectWithinLimits(s.tree.Path(static_cast<int>(b)), o);
  double total = 0.0;
  for (const auto& b : s.tree.branches) total += b.probability;
  EXPECT_NEAR(total, 1.0, 1e-12);
}

namespace {
// The crossing scene with four modes of its car: yield (0), go (1), then mode 2 a copy of
// mode copy2 shifted dx2 metres along x and mode 3 a copy of copy3 shifted dx3; probabilities p.
PlanningProblem FourModeCrossing(int copy2, double dx2, int copy3, double dx3, std::vector<double> p) {
  PlanningProblem problem = CrossingScene();
  auto& modes = problem.forecast.agents[0].modes;
  modes.push_back(modes[copy2]);
  modes.push_back(modes[copy3]);
  for (ForecastState& st : modes[2]) st.x += dx2;
  for (ForecastState& st : modes[3]) st.x += dx3;
  problem.forecast.mode_probabilities = std::move(p);
  return problem;
}
}  // namespace

TEST(Planner, PrunesRareModesAndMergesDuplicates) {
  // Mode 2: a copy of mode 1 ("go"); mode 3: a rare mode (p = 0.01).
  const PlanningProblem problem = FourModeCrossing(1, 0.0, 0, 3.0, {0.45, 0.3, 0.24, 0.01});
  PlannerOptions o;
  o.time_budget_s = 10.0;
  Planner planner(o);
  const PlanSummary s = planner.Plan(problem);
  ASSERT_FALSE(s.used_fallback()) << s.BriefReport();
  ASSERT_EQ(s.tree.branches.size(), 2u);
  for (const auto& b : s.tree.branches) {
    if (b.modes[0] == 0) {
      EXPECT_EQ(b.modes, std::vector<int>{0});
      EXPECT_NEAR(b.probability, 0.45 / 0.99, 1e-12);
    } else {
      EXPECT_EQ(b.modes, (std::vector<int>{1, 2}));
      EXPECT_NEAR(b.probability, 0.54 / 0.99, 1e-12);
    }
  }
  // The pruned mode still constrains the root.
  EXPECT_TRUE(SafetyCheck(s.tree.root, problem.forecast, o.geometry, {3}).collision_free);
}

TEST(Planner, ModesBeyondTheBranchCapConstrainTheRootOnly) {
  // Four distinct modes of the crossing car (yield, and "go" on three paths 3 m apart), each
  // above min_mode_probability: the default cap gives the three most probable a branch.
  const PlanningProblem problem = FourModeCrossing(1, 3.0, 1, 6.0, {0.4, 0.25, 0.2, 0.15});
  PlannerOptions o;
  o.time_budget_s = 10.0;
  EXPECT_EQ(o.max_branches, 3);
  Planner planner(o);
  const PlanSummary s = planner.Plan(problem);
  ASSERT_FALSE(s.used_fallback()) << s.BriefReport();
  ASSERT_EQ(s.tree.branches.size(), 3u);
  for (size_t b = 0; b < 3; ++b) {
    EXPECT_EQ(s.tree.branches[b].modes, std::vector<int>{static_cast<int>(b)});
    EXPECT_NEAR(s.tree.branches[b].probability, problem.forecast.mode_probabilities[b] / 0.85, 1e-12);
  }
  ExpectTreeSafe(s, problem, o);  // the root against all four modes, each branch its own
  // Raising the cap gives the fourth mode its branch.
  o.max_branches = 4;
  Planner four(o);
  const PlanSummary s4 = four.Plan(problem);
  ASSERT_FALSE(s4.used_fallback()) << s4.BriefReport();
  EXPECT_EQ(s4.tree.branches.size(), 4u);
}

TEST(Planner, InvalidInputThrowsNamingTheField) {
  PlannerOptions bad;
  bad.branch_time_s = 0.05;
  std::string why;
  EXPECT_FALSE(bad.IsValid(&why));
  EXPECT_NE(why.find("branch_time_s"), std::string::npos);
  EXPECT_THROW(Planner{bad}, ConfigError);
  PlanningProblem problem = CrossingScene();
  problem.ego.v = std::nan("");
  Planner planner;
  EXPECT_THROW(planner.Plan(problem), ConfigError);
  problem = CrossingScene();
  problem.forecast.mode_probabilities = {0.5, 0.6};
  try {
    planner.Plan(problem);
    ADD_FAILURE() << "no throw";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("mode_probabilities"), std::string::npos);
  }
}

// The shared trigonometry (StateTrig) and the known steering bound give exactly what the
// plain calls give; the bound's early exit (the rate-reachable steering at or above the
// bound) exactly what the formula min(bound, max(atan(a_lat L / v^2), reachable)) gives.
TEST(Vehicle, SharedTrigonometryAndAKnownBoundGiveTheSameBits) {
  VehicleLimits limits;
  limits.max_lateral_acceleration = 3.0;
  EgoGeometry geometry;
  const double bound = SteeringBound(limits, geometry);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  int early = 0;
  for (int i = 0; i < 5000; ++i) {
    StateVector z;
    z << 50 * uni(rng), 50 * uni(rng), 10 + 10 * uni(rng), 4 * uni(rng), 3 * uni(rng), 0.6 * uni(rng);
    const InputVector u(2 * uni(rng), 0.5 * uni(rng));
    const StateTrig trig = StateTrig::Of(z);
    ASSERT_TRUE(Step(z, u, 0.1, 2.8) == Step(z, u, 0.1, 2.8, trig));
    StateMatrix A1, A2;
    ControlMatrix B1, B2;
    Linearize(z, u, 0.1, 2.8, &A1, &B1);
    Linearize(z, u, 0.1, 2.8, trig, &A2, &B2);
    ASSERT_TRUE(A1 == A2 && B1 == B2);
    const double v = i % 7 == 0 ? 0.0 : 12 + 12 * uni(rng), from = 0.8 * uni(rng), dt = 0.1 * (1 + i % 3);
    const double reachable = std::abs(from) - limits.max_steering_rate * dt;
    const double formula =
        v > 0 ? std::min(bound, std::max(std::atan(limits.max_lateral_acceleration * geometry.wheelbase_m / (v * v)),
                                         reachable))
              : bound;
    early += v > 0 && reachable >= bound;
    ASSERT_EQ(SteeringBoundAt(bound, limits, geometry, v, from, dt), formula) << v << " " << from << " " << dt;
    ASSERT_EQ(SteeringBoundAt(limits, geometry, v, from, dt), formula);
  }
  EXPECT_GT(early, 50);  // the early exit was exercised
}

TEST(Safety, BoxClearanceByHand) {
  // Ego 4.8 x 1.9 at the origin heading +x; an identical box 10 m ahead: gap 10 - 4.8 = 5.2 m.
  JointForecast f;
  f.mode_probabilities = {1.0};
  AgentForecastTrack a;
  a.length_m = 4.8;
  a.width_m = 1.9;
  a.modes = {{ForecastState{10.0, 0.0, 0.0}}};
  f.agents = {a};
  Trajectory t = {TrajectoryPoint{}};
  t[0].v = 5.0;
  SafetyReport r = SafetyCheck(t, f, EgoGeometry{});
  EXPECT_NEAR(r.min_clearance_m, 5.2, 1e-12);
  EXPECT_TRUE(r.collision_free);
  // Beside it, 2.4 m to the left: 2.4 - 1.9 = 0.5 m (two circles per box would say -0.66 m).
  f.agents[0].modes[0][0] = ForecastState{0.0, 2.4, 0.0};
  EXPECT_NEAR(SafetyCheck(t, f, EgoGeometry{}).min_clearance_m, 0.5, 1e-12);
  // Turned 90 deg, 10 m ahead: its half width 0.95 along x, so 10 - 0.95 - 2.4 = 6.65 m.
  f.agents[0].modes[0][0] = ForecastState{10.0, 0.0, kPi / 2};
  EXPECT_NEAR(SafetyCheck(t, f, EgoGeometry{}).min_clearance_m, 6.65, 1e-12);
  // Overlapping by 0.8 m along x: penetration depth 0.8.
  f.agents[0].modes[0][0] = ForecastState{4.0, 0.0, 0.0};
  r = SafetyCheck(t, f, EgoGeometry{});
  EXPECT_NEAR(r.min_clearance_m, -0.8, 1e-12);
  EXPECT_FALSE(r.collision_free);
}

TEST(Safety, ResponsibilityExcusesFollowersAndAStoppedEgoOnly) {
  // An agent 4.0 m behind the ego's centre doing 10 m/s: its box (x in [-6.4, -1.6]) overlaps
  // the ego's ([-2.4, 2.4]) by 0.8 m, but a rear-end is the follower's fault.
  JointForecast f;
  f.mode_probabilities = {1.0};
  AgentForecastTrack a;
  a.length_m = 4.8;
  a.width_m = 1.9;
  a.modes = {{ForecastState{-4.0, 0.0, 0.0}, ForecastState{-3.0, 0.0, 0.0}, ForecastState{-2.0, 0.0, 0.0}}};
  f.agents = {a};
  Trajectory t(1);
  t[0].t = 0.1;
  t[0].v = 5.0;
  EXPECT_TRUE(SafetyCheck(t, f, EgoGeometry{}).collision_free);
  Responsibility strict;
  strict.excuse_followers = false;
  strict.excuse_stopped_ego = false;
  EXPECT_FALSE(SafetyCheck(t, f, EgoGeometry{}, {}, 0.0, kInf, strict).collision_free);
  // An agent crossing level with the ego's centre (x = 0, heading 90 deg, moving) is not
  // behind it: the ego must clear it.
  f.agents[0].modes[0] = {ForecastState{0.0, -1.0, kPi / 2}, ForecastState{0.0, 0.0, kPi / 2},
                          ForecastState{0.0, 1.0, kPi / 2}};
  EXPECT_FALSE(SafetyCheck(t, f, EgoGeometry{}).collision_free);
  // ... unless the ego stands: then the moving agent drives into it.
  t[0].v = 0.0;
  EXPECT_TRUE(SafetyCheck(t, f, EgoGeometry{}).collision_free);
  // A parked (not moving) agent is not excused from behind: the ego backed or drove into it.
  f.agents[0].modes[0] = {ForecastState{-4.0, 0.0, 0.0}, ForecastState{-4.0, 0.0, 0.0}};
  t[0].v = 5.0;
  EXPECT_FALSE(SafetyCheck(t, f, EgoGeometry{}).collision_free);
  // A standing ego is excused from any agent, moving or not (the metric's stopped_ego).
  t[0].v = 0.0;
  EXPECT_TRUE(SafetyCheck(t, f, EgoGeometry{}).collision_free);
}

// ExpectedCollisions by hand: the ego drives along +x at 5 m/s from x = 0 for 2 s (points
// every 0.1 s). Agent A (own probabilities 0.3 / 0.7) stands across the lane at x = 6 in mode
// 0 and 3 m to the side in mode 1; agent B (no own probabilities: the joint 0.6 / 0.4) stands
// at x = 20 in both modes, out of reach. Only A's mode 0 collides: expected 0.3; first overlap
// where the ego's front (x + 2.4) reaches A's near side (6 - 0.95), x >= 2.65, at t = 0.6 s.
TEST(Safety, ExpectedCollisionsSumTheCollidingModesProbabilities) {
  JointForecast f;
  f.mode_probabilities = {0.6, 0.4};
  AgentForecastTrack a;
  a.length_m = 4.5;
  a.width_m = 1.9;
  a.mode_probabilities = {0.3, 0.7};
  a.modes = {std::vector<ForecastState>(20, ForecastState{6.0, 0.0, kPi / 2}),
             std::vector<ForecastState>(20, ForecastState{6.0, 3.0 + 2.25 + 0.95 + 0.1, kPi / 2})};
  AgentForecastTrack b = a;
  b.mode_probabilities.clear();
  b.modes = {std::vector<ForecastState>(20, ForecastState{20.0, 0.0, 0.0}),
             std::vector<ForecastState>(20, ForecastState{20.0, 0.0, 0.0})};
  f.agents = {a, b};
  Trajectory t;
  for (int i = 0; i <= 20; ++i) {
    TrajectoryPoint p;
    p.t = 0.1 * i;
    p.x = 5.0 * p.t;
    p.v = 5.0;
    t.push_back(p);
  }
  CollisionRisk r = ExpectedCollisions(t, f, EgoGeometry{});
  EXPECT_NEAR(r.expected_collisions, 0.3, 1e-12);
  EXPECT_EQ(r.colliding_modes, 1);
  EXPECT_NEAR(r.first_contact_s, 0.6, 1e-9);
  // B in the lane at x = 8 in both modes: both count, with the joint probabilities (1.0 in all).
  for (auto& m : f.agents[1].modes) m.assign(20, ForecastState{8.0, 0.0, 0.0});
  r = ExpectedCollisions(t, f, EgoGeometry{});
  EXPECT_NEAR(r.expected_collisions, 0.3 + 0.6 + 0.4, 1e-12);
  EXPECT_EQ(r.colliding_modes, 3);
  // A standing ego is responsible for nothing (the stopped-ego excuse): no expected collision.
  for (TrajectoryPoint& p : t) {
    p.x = 4.0;
    p.v = 0.0;
  }
  r = ExpectedCollisions(t, f, EgoGeometry{});
  EXPECT_EQ(r.expected_collisions, 0.0);
  EXPECT_EQ(r.first_contact_s, kInf);
}

// Right of way (safety.h): a straight road along +x, the ego at the origin, its strip 1.25 m
// either side of y = 0 (half of 1.9 m plus 0.3 m).
namespace {
AgentForecastTrack CarAlong(const Polyline& path, double v0, double accel, double v_max) {
  AgentForecastTrack a;
  a.length_m = 4.5;
  a.width_m = 1.9;
  a.modes = {AgentAlongPath(path, 0.0, v0, accel, v_max, 50, 0.1, 0.0, 0.1, 0.0)};
  return a;
}
RightOfWay RowOf(const std::vector<AgentForecastTrack>& agents, const Polyline& centreline,
                 const Responsibility& rule = {}) {
  JointForecast f;
  f.mode_probabilities = {1.0};
  f.agents = agents;
  return YieldingModes(f, centreline, 0.95 + 0.3, {0.0, 0.0}, rule);
}
}  // namespace

TEST(Safety, RightOfWayExcusesATurnAcrossAndAPullOutOnly) {
  const Polyline road = {{-10.0, 0.0}, {150.0, 0.0}};
  // An oncoming car in its lane (y = 3.5) at 6 m/s: straight on, never excused.
  const AgentForecastTrack straight = CarAlong({{40.0, 3.5}, {-100.0, 3.5}}, 6.0, 0.0, 6.0);
  // The same car turning left across the ego's lane at x = 20 (a right angle after 15 m):
  // it could stop in 6^2 / 8 = 4.5 m, so it yields, from where its turn starts (the corner,
  // 15 m at 6 m/s: t = 2.5 s) and not before.
  const AgentForecastTrack turner = CarAlong({{40.0, 3.5}, {25.0, 3.5}, {25.0, -30.0}}, 6.0, 0.0, 6.0);
  RightOfWay row = RowOf({straight, turner}, road);
  EXPECT_FALSE(row.Excused(0, 0, 5.0));
  EXPECT_FALSE(row.Excused(1, 0, 2.3));
  EXPECT_TRUE(row.Excused(1, 0, 2.7));
  // At 14 m/s the same turn begins 1.1 s ahead (15 m) and its stopping distance is 24.5 m:
  // it has committed, so the ego keeps clear of it.
  row = RowOf({CarAlong({{40.0, 3.5}, {25.0, 3.5}, {25.0, -30.0}}, 14.0, 0.0, 14.0)}, road);
  EXPECT_FALSE(row.Excused(0, 0, 3.0));
  // The ego turning left across the lane of a straight oncoming car: the ego gives way.
  const Polyline left_turn = {{-10.0, 0.0}, {20.0, 0.0}, {20.0, 60.0}};
  row = RowOf({CarAlong({{40.0, 3.5}, {-100.0, 3.5}}, 6.0, 0.0, 6.0)}, left_turn);
  EXPECT_FALSE(row.Excused(0, 0, 4.0));
  // A car waiting at a side road on the right (nose at y = -3), pulling out: it yields once it
  // moves; the same car waiting in the ego's lane ahead (a queue) is never excused.
  const AgentForecastTrack pull_out = CarAlong({{20.0, -5.5}, {20.0, 30.0}}, 0.0, 2.0, 8.0);
  const AgentForecastTrack queue = CarAlong({{20.0, 0.0}, {120.0, 0.0}}, 0.0, 2.0, 8.0);
  row = RowOf({pull_out, queue}, road);
  EXPECT_TRUE(row.Excused(0, 0, 2.0));
  EXPECT_FALSE(row.Excused(1, 0, 2.0));
  // A pedestrian (a short box) keeps its way; and the rule can be switched off.
  AgentForecastTrack walker = pull_out;
  walker.length_m = 0.6;
  walker.width_m = 0.6;
  EXPECT_FALSE(RowOf({walker}, road).Excused(0, 0, 2.0));
  Responsibility off;
  off.excuse_yielding = false;
  EXPECT_FALSE(RowOf({turner}, road, off).Excused(0, 0, 4.0));
  // The independent check follows it: the turner crosses the ego's standing box at x = 25
  // ... and is excused there; without the rule it is a collision.
  JointForecast f;
  f.mode_probabilities = {1.0};
  f.agents = {turner};
  Trajectory t(1);
  t[0] = TrajectoryPoint{3.1, 25.0, 0.0, 1.0, 0.0};
  row = RowOf({turner}, road);
  EXPECT_FALSE(SafetyCheck(t, f, EgoGeometry{}).collision_free);
  EXPECT_TRUE(SafetyCheck(t, f, EgoGeometry{}, {}, 0.0, kInf, {}, &row).collision_free);
}

TEST(Safety, AGivingWayCarWaitsWhereItStands) {
  // A car parked at x = 20 with its left side 0.1 m into the ego's path (centre y = -1.8,
  // box up to y = -0.85; the ego's box spans +-0.95 about y = 0), and a forecast that pulls
  // out towards the lane from standstill: excused once it starts to (RightOfWay), but it
  // gives way by waiting where it stands then, not by vanishing.
  const Polyline road = {{-10.0, 0.0}, {150.0, 0.0}};
  const AgentForecastTrack pull_out =
      CarAlong({{20.0, -1.8}, {22.0, -1.8}, {26.0, -0.3}, {60.0, -0.3}}, 0.0, 1.0, 3.0);
  const RightOfWay row = RowOf({pull_out}, road);
  ASSERT_LT(row.ExcusedFrom(0, 0), 2.5);  // where its bend starts, 2 m on
  EXPECT_TRUE(row.Excused(0, 0, 4.0));
  JointForecast f;
  f.dt_s = 0.1;
  f.mode_probabilities = {1.0};
  f.agents = {pull_out};
  auto straight = [](double y) {  // 5 m/s along the lane at offset y: x = 20 at t = 4 s
    Trajectory t;
    for (int n = 0; n <= 60; ++n) t.push_back(TrajectoryPoint{0.1 * n, 5.0 * 0.1 * n, y, 5.0, 0.0});
    return t;
  };
  // On the lane centre the ego runs into the part of the parked car that stands in the lane.
  EXPECT_FALSE(SafetyCheck(straight(0.0), f, EgoGeometry{}, {}, 0.0, kInf, {}, &row).collision_free);
  // 0.1 m left of where the car waits (its box when it starts to give way) the ego is clear,
  // though not of where its forecast goes (y = -0.3, the box up to 0.65).
  double top = -kInf;
  for (const Vec2& c : ForecastBox(pull_out, f.At(0, 0, row.ExcusedFrom(0, 0))).Corners()) top = std::max(top, c.y);
  ASSERT_LT(top, 0.0);
  const double y_clear = top + 0.5 * EgoGeometry{}.width_m + 0.1;
  EXPECT_TRUE(SafetyCheck(straight(y_clear), f, EgoGeometry{}, {}, 0.0, kInf, {}, &row).collision_free);
  EXPECT_FALSE(SafetyCheck(straight(y_clear), f, EgoGeometry{}).collision_free);
}

// Cars (4.5 x 1.9 m) parked along the right edge of a straight lane lane_width_m wide, their
// left sides `into_m` into it, every `spacing_m` from x = x0; K equal modes standing still,
// position std 0.05 m + sigma_rate per second.
struct ParkedRow {
  double lane_width_m = 3.6, into_m = 0.3, x0 = 12.0, spacing_m = 6.5, sigma_rate = 0.0;
  int cars = 5, modes = 3;
};
PlanningProblem ParkedCarsScene(double ego_v, const ParkedRow& row = {}) {
  PlanningProblem p;
  p.ego.v = ego_v;
  p.corridor = StraightCorridor(-10.0, 150.0, row.lane_width_m);
  p.desired_speed_mps = 8.0;
  p.forecast.dt_s = 0.1;
  p.forecast.mode_probabilities.assign(row.modes, 1.0 / row.modes);
  for (int c = 0; c < row.cars; ++c) {
    AgentForecastTrack a;
    a.id = "parked" + std::to_string(c);
    a.length_m = 4.5;
    a.width_m = 1.9;
    const double x = row.x0 + row.spacing_m * c, y = -0.5 * row.lane_width_m - 0.95 + row.into_m;
    for (int k = 0; k < row.modes; ++k)
      a.modes.push_back(AgentAlongPath({{x, y}, {x + 1.0, y}}, 0.0, 0.0, 0.0, 0.0, 50, 0.1, 0.0,
                                       0.05, row.sigma_rate));
    p.forecast.agents.push_back(a);
  }
  return p;
}

PlannerOptions WorkBudgetOptions() {
  PlannerOptions o;
  o.time_budget_s = 0.0;
  o.work_budget_qp_iterations = 2000;
  return o;
}

// Replans `cycles` times, the ego moved to each plan's next state; fails on any fallback.
// Returns the ego's final state.
EgoState DriveClosedLoop(PlanningProblem q, const PlannerOptions& o, int cycles) {
  Planner loop(o);
  for (int cycle = 0; cycle < cycles; ++cycle) {
    const PlanSummary c = loop.Plan(q);
    EXPECT_FALSE(c.used_fallback()) << "cycle " << cycle << ": " << c.BriefReport() << " " << c.blocker.Describe();
    if (c.used_fallback()) break;
    const TrajectoryPoint& n = c.execute[1];
    q.ego = {n.x, n.y, n.v, n.heading, n.acceleration, n.steering};
  }
  return q.ego;
}

// Contacts (safety.h): an ego at the origin doing 5 m/s along +x (its box at the first step
// centred at x = 0.5), one agent of 4.5 x 1.9 m per case.
namespace {
PlanningProblem ContactScene(double x0, double v) {
  return OneAgentAhead(5.0, -20.0, 200.0, "other", 4.5, 1.9, x0, v);
}
}  // namespace

TEST(Safety, AContactFromBehindIsTheAgentsAndOneAheadIsTheEgos) {
  const EgoGeometry g;
  // From behind at 10 m/s: at 0.1 s its centre is at -3.5 + 1.0 = -2.5, its box reaching
  // -0.25, the ego's box (length g.length_m) from 0.5 - length/2: overlapping.
  const PlanningProblem rear = ContactScene(-3.5, 10.0);
  const std::vector<Contact> c = Contacts(rear.forecast, rear.ego, g, Responsibility{});
  ASSERT_EQ(c.size(), 1u);
  EXPECT_LT(c[0].clearance_m, 0.0);
  EXPECT_TRUE(c[0].blameless);
  EXPECT_TRUE(c[0].behind);
  // A slower car just ahead that the ego has run into: the ego's contact.
  const PlanningProblem lead = ContactScene(3.5, 2.0);
  const std::vector<Contact> d = Contacts(lead.forecast, lead.ego, g, Responsibility{});
  EXPECT_LT(d[0].clearance_m, 0.0);
  EXPECT_FALSE(d[0].blameless);
  EXPECT_FALSE(d[0].behind);
  // 10 m ahead: no contact.
  const PlanningProblem apart = ContactScene(12.0, 5.0);
  EXPECT_GT(Contacts(apart.forecast, apart.ego, g, Responsibility{})[0].clearance_m, 3.0);
}

TEST(Planner, AContactTheEgoIsNotToBlameForDoesNotStopItPlanning) {
  const PlannerOptions o = WorkBudgetOptions();
  // The rear-ender passes through the ego: the planner plans (held to it, every plan would be
  // infeasible and every fallback unverified), and the same plan keeps clear of the rest.
  Planner planner(o);
  const PlanSummary s = planner.Plan(ContactScene(-3.5, 10.0));
  EXPECT_FALSE(s.used_fallback()) << s.BriefReport() << " " << s.blocker.Describe();
  EXPECT_TRUE(s.verified_safe);
  // The excuse holds on the next cycle, the follower's centre now beside the ego's (a fresh
  // observation would call this contact the ego's: the agent is not behind any more) ...
  PlanningProblem next = ContactScene(-1.0, 10.0);
  const PlanSummary s2 = planner.Plan(next);
  EXPECT_FALSE(s2.used_fallback()) << s2.BriefReport() << " " << s2.blocker.Describe();
  // ... and the ego's own contact with a slower car ahead is a constraint: it brakes.
  Planner other(o);
  const PlanSummary t = other.Plan(ContactScene(3.5, 2.0));
  EXPECT_TRUE(t.used_fallback());
  EXPECT_EQ(t.blocker.agent_id, "other");
}

// A cyclist crosses 3.1 m ahead of an ego at 1.5 m/s from 1.2 s on, through where any stop
// leaves the ego's front (a cyclist is always kept clear of: no right-of-way excuse). Getting
// the ego's centre past it first (a side contact behind that is the cyclist's) would take
// more than the acceleration limit. Only an ego that stands still by then is clear of blame (the
// stopped-ego excuse after the branching time). The speed-tracking candidates only approach
// 0 and creep on into its path, so without the firm stop every plan is infeasible; with it
// the planner plans the stop (no fallback), and what it executes stands before the cyclist
// arrives.
PlanningProblem CyclistCrossingAheadOfASlowEgo() {
  PlanningProblem p = OneAgentAhead(1.5, -10.0, 150.0, "cyclist", 2.0, 0.7, 0.0, 0.0);
  p.desired_speed_mps = 8.0;
  AgentForecastTrack& a = p.forecast.agents[0];
  // Its front reaches y = -1.3 (the ego's right side less the clearance) at 1.2 s.
  a.modes[0] = AgentAlongPath({{3.1, -30.0}, {3.1, 30.0}}, 21.7, 5.0, 0.0, 5.0,
                              static_cast<int>(a.modes[0].size()), 0.1, 0.0, 0.05, 0.0);
  return p;
}

// One cycle of a fresh planner on q, WorkBudgetOptions() changed by set(options).
template <typename Set>
PlanSummary PlanOnce(const PlanningProblem& q, Set set) {
  PlannerOptions o = WorkBudgetOptions();
  set(o);
  Planner planner(o);
  return planner.Plan(q);
}

// A planned stop (no fallback, verified, within the limits), checked here against the whole
// forecast, every time step: clear, an agent's passing through the standing ego excused; and
// the ego stands (below the excuse's 0.05 m/s) from stand_from_s on.
void ExpectAPlannedStopStandingFrom(const PlanSummary& with, const PlanningProblem& q, double stand_from_s) {
  EXPECT_FALSE(with.used_fallback()) << with.BriefReport() << " " << with.blocker.Describe();
  EXPECT_TRUE(with.planned_stop);
  EXPECT_TRUE(with.verified_safe);
  ExpectWithinLimits(with.execute, PlannerOptions{});
  const SafetyReport r = SafetyCheck(with.execute, q.forecast, PlannerOptions{}.geometry);
  EXPECT_TRUE(r.collision_free) << r.min_clearance_m << " at " << r.worst_time_s;
  for (const TrajectoryPoint& p : with.execute)
    if (p.t >= stand_from_s) {
      EXPECT_LT(p.v, 0.05) << "t=" << p.t;
    }
}

TEST(Planner, AFirmStopIsPlannedWhereOnlyAStandingEgoIsClear) {
  const PlanningProblem q = CyclistCrossingAheadOfASlowEgo();
  auto plan = [&q](bool on) { return PlanOnce(q, [on](PlannerOptions& o) { o.stop_candidate = on; }); };
  const PlanSummary without = plan(false);
  EXPECT_TRUE(without.used_fallback()) << without.BriefReport();
  EXPECT_EQ(without.blocker.agent_id, "cyclist") << without.blocker.Describe();
  EXPECT_FALSE(without.planned_stop);
  const PlanSummary with = plan(true);
  // The ego stands (below the excuse's 0.05 m/s) once the cyclist is in the lane, and on.
  ExpectAPlannedStopStandingFrom(with, q, 1.4);
  EXPECT_LT(with.execute.back().v, 1e-3);
}

// An ego creeping at 0.3 m/s (nearly stopped in a junction) and a cyclist that crosses
// through the ego's own box, 1.5 m ahead of its centre, reaching its right side at 0.6 s,
// inside the branching time: no plan can get out of its way, and only an ego that stands by
// then is clear of blame. The braking fallback is verified (its check excuses a standing
// ego, as the metric does); the planned stop is too when its rows excuse a standing ego on
// the root as well (stop_standing_excuse), and without that every attempt falls back.
TEST(Planner, APlannedStopIsKeptClearOnlyWhileItMoves) {
  PlanningProblem q = OneAgentAhead(0.3, -10.0, 150.0, "cyclist", 2.0, 0.7, 0.0, 0.0);
  q.desired_speed_mps = 8.0;
  AgentForecastTrack& a = q.forecast.agents[0];
  a.modes[0] = AgentAlongPath({{1.5, -30.0}, {1.5, 30.0}}, 24.7, 5.0, 0.0, 5.0,
                              static_cast<int>(a.modes[0].size()), 0.1, 0.0, 0.05, 0.0);
  auto plan = [&q](bool on) { return PlanOnce(q, [on](PlannerOptions& o) { o.stop_standing_excuse = on; }); };
  const PlanSummary without = plan(false);
  EXPECT_TRUE(without.used_fallback()) << without.BriefReport();
  EXPECT_TRUE(without.verified_safe) << without.BriefReport();
  EXPECT_FALSE(without.planned_stop);
  const PlanSummary with = plan(true);
  // It stands before the cyclist's box reaches the ego's side (y = -0.95, 0.35 m past the
  // -1.3 it reaches at 0.6 s: at 0.67 s).
  ExpectAPlannedStopStandingFrom(with, q, 0.7);
  // Held to the cyclist on the root, a stop is infeasible: the same plan, checked as the
  // rows without the excuse check it (a standing ego excused only after the branching time),
  // is not clear.
  Responsibility strict;
  strict.excuse_stopped_ego = false;
  EXPECT_FALSE(SafetyCheck(with.execute, q.forecast, PlannerOptions{}.geometry, {}, 0.0, 1.0, strict).collision_free);
}

// A fallback continues the previous plan only while following it takes the ego where the
// plan goes: the plant follows the plan's accelerations, so an ego faster than a plan that
// comes to rest would creep on at the difference. Replanned 0.1 s after a braking fallback
// (the cyclist scene, no planned stop), at the plan's speed the fallback continues the plan;
// 0.1 m/s faster it brakes from where the ego is.
TEST(Planner, APlanThatComesToRestIsContinuedOnlyAtItsSpeed) {
  auto second = [](double dv) {
    PlannerOptions o = WorkBudgetOptions();
    o.stop_candidate = false;
    Planner planner(o);
    PlanningProblem q = CyclistCrossingAheadOfASlowEgo();
    const PlanSummary s0 = planner.Plan(q);
    EXPECT_TRUE(s0.used_fallback()) << s0.BriefReport();
    const TrajectoryPoint& n = s0.execute[1];
    q.ego = {n.x, n.y, n.v + dv, n.heading, n.acceleration, n.steering};
    return planner.Plan(q);
  };
  const PlanSummary same = second(0.0), faster = second(0.1);
  ASSERT_TRUE(same.used_fallback()) << same.BriefReport();
  EXPECT_EQ(same.fallback, FallbackKind::kPreviousPlan) << same.BriefReport();
  ASSERT_TRUE(faster.used_fallback()) << faster.BriefReport();
  EXPECT_NE(faster.fallback, FallbackKind::kPreviousPlan) << faster.BriefReport();
  EXPECT_LT(faster.execute.back().v, 1e-6);
}

// An ego handed over at 20 m/s pointing 10 deg out of its lane (a logged pose at a ramp's
// end): straightening that heading takes it about 2 m sideways at a comfortable lateral
// acceleration, so the corridor allows the swing; a swing allowance from half the curvature
// limit (0.17 m) made every cycle infeasible until the ego had braked to a stop.
TEST(Planner, AFastEgoPointingOutOfItsLaneIsAllowedTheSwingOfStraightening) {
  PlanningProblem p;
  p.ego.v = 20.0;
  p.ego.heading = 0.18;
  p.corridor = StraightCorridor(-10.0, 300.0, 3.5);
  p.desired_speed_mps = 20.0;
  p.forecast.dt_s = 0.1;
  const PlannerOptions o = WorkBudgetOptions();
  Planner planner(o);
  const PlanSummary s = planner.Plan(p);
  EXPECT_FALSE(s.used_fallback()) << s.BriefReport() << " " << s.blocker.Describe();
  // It straightens: the heading is back within 1 deg of the lane's by the horizon's end.
  EXPECT_LT(std::abs(s.execute.back().heading), 1.0 * kPi / 180.0);
  // Within the lateral-acceleration limit (v^2 tan(steering) / wheelbase, 8 m/s^2): without
  // it the plan straightened at 15.7 m/s^2, which no car's tyres give.
  double lateral = 0.0;
  for (const TrajectoryPoint& q : s.execute)
    lateral = std::max(lateral, q.v * q.v * std::abs(std::tan(q.steering)) / o.geometry.wheelbase_m);
  EXPECT_LE(lateral, o.limits.max_lateral_acceleration + 1e-6);
  EXPECT_GT(lateral, 0.5 * o.limits.max_lateral_acceleration);  // it does use it
  EXPECT_TRUE(CheckLimits(s.execute, o.limits, o.geometry).within_limits);
  // The limit checks see a trajectory that breaks it.
  Trajectory swerve = s.execute;
  for (TrajectoryPoint& q : swerve) {  // a steady -0.1 rad: 14 m/s^2 at 20 m/s
    q.steering = -0.1;
    q.steering_rate = 0.0;
  }
  const LimitReport r = CheckLimits(swerve, o.limits, o.geometry);
  EXPECT_FALSE(r.within_limits);
  EXPECT_NE(r.first_violation.find("lateral acceleration"), std::string::npos) << r.first_violation;
}

// A lane 3.6 m wide with cars parked along its right edge, 0.3 m into the lane: the gap
// beside them is 0.5 m at the lane centre, wide enough with boxes, not with two circles per box.
TEST(Planner, PassesParkedCarsInANarrowLane) {
  const PlanningProblem problem = ParkedCarsScene(8.0);
  const PlannerOptions o = WorkBudgetOptions();
  Planner planner(o);
  const PlanSummary s = planner.Plan(problem);
  ASSERT_FALSE(s.used_fallback()) << s.BriefReport() << " " << s.blocker.Describe();
  EXPECT_TRUE(s.verified_safe);
  EXPECT_GE(s.margins.collision_m, 0.0);
  // It drives past them, not to a stop: about 8 m/s for 5 s.
  EXPECT_GT(s.execute.back().x, 35.0);
  EXPECT_GT(s.execute.back().v, 6.0);
  // Closed loop through the row: every cycle a plan.
  EXPECT_GT(DriveClosedLoop(problem, o, 30).x, 20.0);
}

// A 4.6 m lane (a parking strip inside it, as in AV2 maps) with cars parked 1.6 m into it from
// the right: the lane centre is 0.25 m inside their boxes, so the ego must pass 0.55 m or more
// left of it; their forecast std grows to 1.25 m at 5 s (a learned model's pull-out modes
// do). The logged driver of f4eaa49a passed such a row; started on the lane centre, the
// separating planes point along the road and the SQP stopped behind the first car. The nudge
// (a cold candidate shifted past them) and the back-off held from 1 s get it through.
TEST(Planner, NudgesPastCarsParkedIntoTheLane) {
  // lane 4.6 m, 1.6 m into it, from x = 20 every 6 m, std +0.25 m/s, 4 cars, 1 mode
  const PlanningProblem p = ParkedCarsScene(6.0, ParkedRow{4.6, 1.6, 20.0, 6.0, 0.25, 4, 1});
  const PlannerOptions o = WorkBudgetOptions();
  Planner planner(o);
  const PlanSummary s = planner.Plan(p);
  ASSERT_FALSE(s.used_fallback()) << s.BriefReport() << " " << s.blocker.Describe();
  EXPECT_TRUE(s.verified_safe);
  EXPECT_GT(s.execute.back().x, 20.0);  // beside the first car in 5 s, not stopped behind it
  double max_y = -kInf;
  for (const TrajectoryPoint& q : s.execute) max_y = std::max(max_y, q.y);
  EXPECT_GT(max_y, 0.55);  // beside them, left of the lane centre
  // 7 s of closed loop: along the whole row (the last car at x = 38), still at speed. (The
  // smooth solve, smooth_jerk_weight, slows to 4.9 m/s beside the first car and speeds up
  // again more gently than the sharp one: x 36.2 m at 6 s, against 41.5.)
  const EgoState end = DriveClosedLoop(p, o, 70);
  EXPECT_GT(end.x, 38.0);
  EXPECT_GT(end.v, 6.0);
}

TEST(Planner, TheNudgeAsReferenceSteersPastACarTheHorizonMeetsParked) {
  // 624a047f from 5.0 s: a car parked at the kerb of a 4.4 m lane, its left side 0.5 m right
  // of the lane centre, first met at the horizon's end (45 m ahead of an ego at 7.5 m/s).
  // Passing it takes a shift of 0.8 m (clearance_m kept), inside the lane.
  const PlanningProblem p = ParkedCarsScene(7.5, ParkedRow{4.4, 1.7, 45.0, 6.0, 0.0, 1, 1});
  auto drive = [&](bool nudge_reference) {
    PlannerOptions o = WorkBudgetOptions();
    o.work_budget_qp_iterations = 200;
    o.nudge_reference = nudge_reference;
    Planner loop(o);
    PlanningProblem q = p;
    double max_y = -kInf;
    for (int cycle = 0; cycle < 70; ++cycle) {
      const PlanSummary c = loop.Plan(q);
      EXPECT_FALSE(c.used_fallback()) << "cycle " << cycle << ": " << c.BriefReport();
      EXPECT_TRUE(c.verified_safe) << "cycle " << cycle;
      const TrajectoryPoint& n = c.execute[1];
      q.ego = {n.x, n.y, n.v, n.heading, n.acceleration, n.steering};
      max_y = std::max(max_y, n.y);
    }
    return std::pair{q.ego, max_y};
  };
  // Pulled to the lane centre, the separating planes at the horizon's end point along the
  // road: the ego slows and stops behind the car, never moving sideways (the case this
  // option is for; if this no longer holds, the test scene no longer shows it).
  const auto [centre, centre_y] = drive(false);
  ASSERT_LT(centre.x, 45.0 - 2.25);
  ASSERT_LT(centre.v, 4.0);
  ASSERT_LT(centre_y, 0.1);
  // Tracking the nudge, it moves left in time and passes at speed within the lane (7 s).
  const auto [nudged, nudged_y] = drive(true);
  EXPECT_GT(nudged.x, 45.0 + 2.25);
  EXPECT_GT(nudged.v, 7.0);
  EXPECT_GT(nudged_y, 0.7);
  EXPECT_LT(nudged_y + 0.5 * EgoGeometry{}.width_m, 2.2);
}

// The ego's own forecast: one mode along the lane at speed v, covariance sigma^2.
EgoForecast StraightEgoForecast(double v, double sigma0, double sigma_rate = 0.0, int steps = 50) {
  EgoForecast e;
  e.probabilities = {1.0};
  e.modes = {AgentAlongPath({{0.0, 0.0}, {200.0, 0.0}}, 0.0, v, 0.0, 30.0, steps, 0.1, 0.0, sigma0, sigma_rate)};
  return e;
}

TEST(Planner, TheEgosForecastSetsTheNominal) {
  PlannerOptions o;
  o.time_budget_s = 0.0;
  o.work_budget_qp_iterations = 2000;
  // Two forecasts of the ego on an empty lane, one along its centre, one 0.6 m left of it:
  // two initial guesses (the nominal, followed by the cold start's controller; it wins the
  // merit comparison with the lane-based candidates when the lane's own lateral pull is off).
  PlanningProblem problem;
  problem.ego.v = 8.0;
  problem.corridor = StraightCorridor(-10.0, 150.0, 3.6);
  problem.desired_speed_mps = 8.0;
  auto guess = [&](double y) {
    problem.ego_forecast = StraightEgoForecast(8.0, 0.05);
    for (auto& st : problem.ego_forecast.modes[0]) st.y = y;
    PlannerOptions no_lane_pull = o;
    no_lane_pull.weights.lateral = 0.0;
    Planner p(no_lane_pull);
    p.Plan(problem);
    return p.last_initial_guess();
  };
  const TrajectoryTree centre = guess(0.0), left = guess(0.6);
  ASSERT_FALSE(centre.branches.empty());
  ASSERT_FALSE(left.branches.empty());
  EXPECT_NEAR(centre.branches[0].states.back().y, 0.0, 0.05);
  EXPECT_GT(left.branches[0].states.back().y - centre.branches[0].states.back().y, 0.25);
  // The QP tracks the nominal's path: at the horizon the plan sits where the lateral costs
  // balance, 0.6 w_nominal / (w_nominal + w_lateral) = 0.6 * 1 / 3 = 0.2 m left.
  auto end_y = [&](double y) {
    problem.ego_forecast = StraightEgoForecast(8.0, 0.05);
    for (auto& st : problem.ego_forecast.modes[0]) st.y = y;
    Planner p(o);
    const PlanSummary s = p.Plan(problem);
    EXPECT_FALSE(s.used_fallback()) << s.BriefReport();
    return s.execute.back().y;
  };
  EXPECT_NEAR(end_y(0.0), 0.0, 0.02);
  EXPECT_NEAR(end_y(0.6), 0.6 * o.weights.nominal / (o.weights.nominal + o.weights.lateral), 0.03);
  // A forecast that leaves the corridor (3 m left, in the next lane) is not tracked.
  EXPECT_NEAR(end_y(3.0), 0.0, 0.02);
  // Without an ego forecast: the lane reference alone.
  problem.ego_forecast = EgoForecast{};
  Planner lane(o);
  EXPECT_NEAR(lane.Plan(problem).execute.back().y, 0.0, 0.02);
  // The mean of two modes weighted by their probabilities: X̄ = 0.25 * 4 t + 0.75 * 10 t.
  EgoForecast two = StraightEgoForecast(4.0, 0.1);
  two.modes.push_back(StraightEgoForecast(10.0, 0.1).modes[0]);
  two.probabilities = {0.25, 0.75};
  EXPECT_NEAR(two.Mean(2.0).x, 0.25 * 8.0 + 0.75 * 20.0, 1e-9);
  EXPECT_NEAR(two.Mean(2.0, {0}).x, 8.0, 1e-9);
}

// An ego doing 12 m/s (desired 12) on a straight lane, and one car ahead in its lane from x0
// at speed v (0: standing), the forecast certain.
PlanningProblem CarAheadInTheLane(double x0, double v) {
  PlanningProblem problem;
  problem.ego.v = 12.0;
  problem.corridor = StraightCorridor(-10.0, 200.0, 3.5);
  problem.desired_speed_mps = 12.0;
  problem.forecast.mode_probabilities = {1.0};
  AgentForecastTrack car;
  car.id = v > 0 ? "leader" : "stopped";
  car.modes = {AgentAlongPath({{x0, 0.0}, {200.0, 0.0}}, 0.0, v, 0.0, v, 50, 0.1, 0.0, 0.05, 0.0)};
  problem.forecast.agents = {car};
  return problem;
}

// The plan of `problem` with options changed by `set`, a deterministic budget; it must not
// fall back.
template <class Set>
PlanSummary PlanWith(const PlanningProblem& problem, Set set) {
  PlannerOptions o;
  o.time_budget_s = 0.0;
  o.work_budget_qp_iterations = 2000;
  set(o);
  Planner planner(o);
  PlanSummary s = planner.Plan(problem);
  EXPECT_FALSE(s.used_fallback()) << s.BriefReport();
  return s;
}

TEST(Planner, TheComfortCostSoftensBraking) {
  // A car stands in the lane 27 m ahead of an ego doing 12 m/s: it must stop within ~22 m
  // (3.3 m/s^2 on average, more at the peak with the jerk limit). With weights.comfort the
  // braking beyond 3.5 m/s^2 costs, so the peak is gentler; the stop is still safe.
  const PlanningProblem problem = CarAheadInTheLane(27.0, 0.0);
  auto hardest = [&](double comfort) {
    const PlanSummary s = PlanWith(problem, [&](PlannerOptions& o) { o.weights.comfort = comfort; });
    double a_min = 0.0;
    for (const auto& b : s.tree.branches)
      for (const auto& p : s.tree.Path(static_cast<int>(&b - s.tree.branches.data()))) a_min = std::min(a_min, p.acceleration);
    return a_min;
  };
  const double plain = hardest(0.0), soft = hardest(50.0);
  EXPECT_LT(plain, -3.5);  // the scene needs hard braking somewhere in the tree
  EXPECT_GT(soft, plain + 0.2) << "plain " << plain << " soft " << soft;
}

TEST(Planner, TheExcessJerkCostLowersThePeakJerk) {
  // The standing car of TheComfortCostSoftensBraking: the plain plan brakes into it at the
  // jerk limit; with weights.excess_jerk the jerk beyond comfortable_jerk costs.
  const PlanningProblem problem = CarAheadInTheLane(27.0, 0.0);
  auto peak_jerk = [&](double weight) {
    const PlanSummary s = PlanWith(problem, [&](PlannerOptions& o) { o.weights.excess_jerk = weight; });
    double peak = 0.0;
    const auto path = s.tree.Path(0);
    for (size_t i = 1; i < path.size(); ++i)
      peak = std::max(peak, std::abs(path[i].acceleration - path[i - 1].acceleration) / (path[i].t - path[i - 1].t));
    return peak;
  };
  const double plain = peak_jerk(0.0), soft = peak_jerk(20.0);
  EXPECT_GT(plain, 5.0);
  EXPECT_LT(soft, plain - 1.0) << "plain " << plain << " soft " << soft;
}

TEST(Planner, JerkIsSpentOnlyWhereTheSmoothSolveCannotBeMadeSafe) {
  // smooth_jerk_weight: each cycle is solved with it first, and again with weights.jerk only
  // when that solve ends violating the constraints.
  auto peak_jerk = [](const PlanSummary& s) {
    double peak = 0.0;
    const auto path = s.tree.Path(0);
    for (size_t i = 1; i < path.size(); ++i)
      peak = std::max(peak, std::abs(path[i].acceleration - path[i - 1].acceleration) / (path[i].t - path[i - 1].t));
    return peak;
  };
  // A car that leaves room to brake comfortably (60 m ahead, standing): the smooth solve is
  // safe and kept, and brakes with less jerk than the plain one.
  const PlanningProblem roomy = CarAheadInTheLane(60.0, 0.0);
  const PlanSummary plain = PlanWith(roomy, [](PlannerOptions& o) { o.smooth_jerk_weight = 0.0; });
  const PlanSummary smooth = PlanWith(roomy, [](PlannerOptions& o) { o.smooth_jerk_weight = 2.0; });
  EXPECT_FALSE(smooth.sharp_retry);
  EXPECT_FALSE(plain.sharp_retry);
  EXPECT_LT(peak_jerk(smooth), peak_jerk(plain) - 1.0) << "plain " << peak_jerk(plain) << " smooth " << peak_jerk(smooth);
  // A car standing 27 m ahead of the ego at 12 m/s needs the jerk limit. A smooth weight so
  // large that its solve prefers the constraints' penalty ends infeasible; the cycle is then
  // solved again with weights.jerk and plans the same safe stop as the plain planner.
  const PlanningProblem tight = CarAheadInTheLane(27.0, 0.0);
  const PlanSummary sharp = PlanWith(tight, [](PlannerOptions& o) { o.smooth_jerk_weight = 0.0; });
  const PlanSummary retried = PlanWith(tight, [](PlannerOptions& o) { o.smooth_jerk_weight = 1e5; });
  EXPECT_TRUE(retried.sharp_retry);
  EXPECT_TRUE(retried.verified_safe);
  EXPECT_GT(retried.margins.collision_m, -1e-2);
  EXPECT_NEAR(retried.tree.Path(0).back().x, sharp.tree.Path(0).back().x, 0.5);
  // Without the retry that weight would not stop in time: the same weight as weights.jerk falls back.
  PlannerOptions o;
  o.time_budget_s = 0.0;
  o.work_budget_qp_iterations = 2000;
  o.weights.jerk = 1e5;
  o.smooth_jerk_weight = 0.0;
  EXPECT_TRUE(Planner(o).Plan(tight).used_fallback());
}

TEST(Planner, TheFollowReferenceSlowsBehindASlowerLeaderEarlier) {
  // A car 35 m ahead at 5 m/s in the ego's lane, the ego at 12 m/s (desired 12). Without the
  // follow reference the speed reference is 12 m/s and the collision rows alone slow the
  // ego; with it (follow.enabled) the branch tracks an IDM rollout behind the car, so the
  // planned speed at the horizon's end is lower and nearer the car's.
  const PlanningProblem problem = CarAheadInTheLane(35.0, 5.0);
  auto end_speed = [&](bool follow) {
    return PlanWith(problem, [&](PlannerOptions& o) { o.follow.enabled = follow; }).tree.Path(0).back().v;
  };
  const double plain = end_speed(false), follow = end_speed(true);
  EXPECT_LT(follow, plain - 0.5) << "plain " << plain << " follow " << follow;
  EXPECT_LT(follow, 8.0);
}

// An empty straight lane 3.5 m wide, the ego 0.6 m left of its centre at speed v (desired
// 8 m/s), its own forecast straight on at v along that line, the std growing from 0 by
// sigma_rate per second; the planner with a deterministic budget.
PlanningProblem OffCentreEgo(double v, double sigma_rate) {
  PlanningProblem problem;
  problem.ego.y = 0.6;
  problem.ego.v = v;
  problem.corridor = StraightCorridor(-10.0, 150.0, 3.5);
  problem.desired_speed_mps = 8.0;
  problem.ego_forecast = StraightEgoForecast(v, 0.0, sigma_rate);
  for (auto& st : problem.ego_forecast.modes[0]) st.y = 0.6;
  return problem;
}

PlannerOptions DeterministicPlanner() {
  PlannerOptions o;
  o.time_budget_s = 0.0;
  o.work_budget_qp_iterations = 2000;
  return o;
}

TEST(Planner, ALargerPredictedSigmaNarrowsTheCorridor) {
  // Nothing pulls the ego to the centre: only the corridor's back-off (risk_beta times the
  // ego's predicted lateral std) moves it.
  PlannerOptions o = DeterministicPlanner();
  o.weights.lateral = 0.0;
  o.weights.nominal = 0.0;
  auto plan = [&](double sigma_rate) {
    Planner planner(o);
    const PlanSummary s = planner.Plan(OffCentreEgo(8.0, sigma_rate));
    EXPECT_FALSE(s.used_fallback()) << s.BriefReport();
    return s;
  };
  const PlanSummary narrow = plan(0.3), wide = plan(0.01);
  // Left corner allowed up to 1.75 - 0.1 - sigma: 1.35 m once sigma reaches 0.3 (1 s, then
  // held: back_off_hold_s), so the ego (left side at 0.6 + 0.95 = 1.55 m) moves right by
  // ~0.2 m; with sigma <= 0.01 it need not move.
  EXPECT_LT(narrow.execute.back().y, 1.75 - 0.1 - 0.3 - 0.95 + 0.05);
  EXPECT_GT(wide.execute.back().y, 0.6 - 0.05);
}

TEST(Planner, AStandingEgoIsNotAskedToOutrunItsGrowingSigma) {
  // The lane and ego of the test above, but the ego stands (a queue ahead holds it): the
  // growing back-off asks the left corner to be 0.2 m further right at 1 s, which a car at
  // rest cannot do. The corridor rows allow the start's excess over each node's back-off
  // (less the recovery per metre driven), so the wait is a plan, not an infeasible cycle.
  PlanningProblem problem = OffCentreEgo(0.0, 0.3);
  problem.forecast.mode_probabilities = {1.0};
  AgentForecastTrack queue;
  queue.id = "queue";
  queue.modes = {AgentAlongPath({{6.0, 0.6}, {7.0, 0.6}}, 0.0, 0.0, 0.0, 0.0, 50, 0.1, 0.0, 0.05, 0.0)};
  problem.forecast.agents = {queue};
  const PlanSummary s = Planner(DeterministicPlanner()).Plan(problem);
  EXPECT_FALSE(s.used_fallback()) << s.BriefReport() << " " << s.blocker.Describe();
  EXPECT_TRUE(s.verified_safe);
}

// A corridor along `c` (a centreline), boundaries 1.75 m either side.
Corridor CorridorAlong(const Polyline& c) {
  Corridor corridor{c, {}, {}};
  for (size_t i = 0; i < c.size(); ++i) {
    const Vec2 d = c[std::min(i + 1, c.size() - 1)] - c[i == c.size() - 1 ? i - 1 : i];
    const Vec2 n = Vec2{-d.y, d.x} * (1.0 / Norm(d));
    corridor.left_boundary.push_back(c[i] + n * 1.75);
    corridor.right_boundary.push_back(c[i] - n * 1.75);
  }
  return corridor;
}

// A hairpin-like left turn (150 deg, radius 10 m) after an 80 m approach: the exit leg runs back
// beside the approach, so the distance to a point 20 m up the exit leg first falls, then rises
// along the approach, then falls again.
Corridor SharpTurnCorridor() {
  Polyline c = {{-80.0, 0.0}};
  double h = 0.0;
  auto step = [&](double ds, double curvature) {
    h += ds * curvature;
    c.push_back(c.back() + Vec2{ds * std::cos(h), ds * std::sin(h)});
  };
  for (int i = 0; i < 160; ++i) step(0.5, 0.0);
  const double arc = 10.0 * 5.0 * kPi / 6.0;
  for (int i = 0; i < 40; ++i) step(arc / 40, 0.1);
  for (int i = 0; i < 120; ++i) step(0.5, 0.0);
  return CorridorAlong(c);
}

TEST(ReferencePath, ProjectNearestIsNotCaughtInALocalMinimum) {
  const Corridor corridor = SharpTurnCorridor();
  ReferencePath ref;
  ref.Build(corridor, {0.0, 0.0}, 1.0);
  const double arc = 10.0 * 5.0 * kPi / 6.0;
  // 20 m up the exit leg (heading 150 deg), 1 m right of it.
  const Vec2 dir{std::cos(5.0 * kPi / 6.0), std::sin(5.0 * kPi / 6.0)};
  const Vec2 q = corridor.centerline[160 + 40 + 40] + Vec2{dir.y, -dir.x} * 1.0;
  int hint = 0;
  const ReferencePath::Point nearest = ref.ProjectNearest(q, &hint);
  EXPECT_NEAR(nearest.lateral, -1.0, 0.05);
  EXPECT_NEAR(nearest.s, 80.0 + arc + 20.0, 0.5);
  // The local search from the path's start stops on the approach, ~30 m to the side: what the
  // planner's relevance filter did before (the car had no rows, and the plan failed its check).
  int from_start = 0;
  EXPECT_GT(std::abs(ref.Project(q, &from_start).lateral), 20.0);
  // Started from the nearest segment, the local search agrees.
  int h = hint;
  EXPECT_NEAR(ref.Project(q, &h).s, nearest.s, 1e-9);
}

// Along +x from x0 for `approach` m, a 90 deg left turn of radius 20 m, then `exit` m
// straight on; points every 0.5 m.
Polyline LeftTurn(double x0, double approach, double exit) {
  Polyline turn = {{x0, 0.0}};
  double h = 0.0;
  auto step = [&] { turn.push_back(turn.back() + Vec2{0.5 * std::cos(h), 0.5 * std::sin(h)}); };
  for (int i = 0; i < static_cast<int>(approach / 0.5); ++i) step();
  for (int i = 0; i < 63; ++i) h += 0.5 / 20.0, step();
  for (int i = 0; i < static_cast<int>(exit / 0.5); ++i) step();
  return turn;
}

TEST(ReferencePath, ASegmentJoinJogIsNotACurveButARealCurveIs) {
  // A straight lane whose polyline jogs 3 deg out and back over 6 m (0.16 m sideways), as
  // lane segments join on a generated highway: no car slows for it. The old estimate over
  // +-2 samples read it as a ~60 m radius (a 13 m/s cap); now no cap below 25 m/s.
  Polyline jog = {{0.0, 0.0}, {100.0, 0.0}};
  const double a = 3.0 * kPi / 180.0;
  jog.push_back(jog.back() + Vec2{3.0 * std::cos(a), 3.0 * std::sin(a)});
  jog.push_back(jog.back() + Vec2{3.0 * std::cos(a), -3.0 * std::sin(a)});
  jog.push_back(jog.back() + Vec2{100.0, 0.0});
  ReferencePath straight;
  straight.Build(CorridorAlong(jog), {0.0, 0.0}, 1.0);
  double lowest = kInf;
  for (double s = 0.0; s < straight.length(); s += 0.5) lowest = std::min(lowest, straight.SpeedCap(s));
  EXPECT_GT(lowest, 25.0);
  // A 90 deg turn of radius 20 m keeps its cap sqrt(3 m/s^2 * 20 m) = 7.75 m/s: the smoothing
  // reads an arc as a slightly tighter one (the cap errs low, within 10 %).
  const Polyline turn = LeftTurn(-60.0, 60.0, 60.0);
  ReferencePath curve;
  curve.Build(CorridorAlong(turn), {0.0, 0.0}, 1.0);
  double in_turn = kInf;
  for (double s = 0.0; s < curve.length(); s += 0.5) in_turn = std::min(in_turn, curve.SpeedCap(s));
  EXPECT_LT(in_turn, std::sqrt(3.0 * 20.0) * 1.001);
  EXPECT_GT(in_turn, std::sqrt(3.0 * 20.0) * 0.9);
  // 100 m before the turn at 20 m/s: v^2 = 400 down to 60 over ~60 m (the cap holds from
  // about 40 m before the arc's middle on the smoothed path) asks for about 2.5-3.5 m/s^2.
  const double b = curve.RequiredDeceleration(0.0, 20.0);
  EXPECT_GT(b, 2.0);
  EXPECT_LT(b, 4.0);
  EXPECT_DOUBLE_EQ(curve.RequiredDeceleration(0.0, 7.0), 0.0);  // under every cap
}

// The hardest braking anywhere in the plan's tree (m/s^2, <= 0).
double HardestBraking(const PlanSummary& s) {
  double a_min = 0.0;
  for (size_t b = 0; b < s.tree.branches.size(); ++b)
    for (const TrajectoryPoint& p : s.tree.Path(static_cast<int>(b))) a_min = std::min(a_min, p.acceleration);
  return a_min;
}

TEST(Planner, AnEgoFasterThanDesiredSlowsComfortably) {
  // An empty straight lane, the ego at 25 m/s, desired 15: the speed reference falls at
  // speed_ramp_deceleration (2 m/s^2), so the plan brakes gently; the old step reference
  // (speed_ramp_deceleration 0) braked much harder.
  PlanningProblem problem;
  problem.ego.v = 25.0;
  problem.corridor = StraightCorridor(-10.0, 300.0, 3.6);
  problem.desired_speed_mps = 15.0;
  PlannerOptions o = DeterministicPlanner();
  Planner ramp(o);
  const PlanSummary gentle = ramp.Plan(problem);
  ASSERT_FALSE(gentle.used_fallback()) << gentle.BriefReport();
  EXPECT_GT(HardestBraking(gentle), -2.6);
  EXPECT_LT(gentle.execute.back().v, 25.0 - 2.0 * 4.0);  // it does slow down
  // The ramp against the step, both with the sharp solve (the smooth one, smooth_jerk_weight,
  // softens the step too: -3.6 m/s^2).
  o.smooth_jerk_weight = 0.0;
  const PlanSummary sharp_gentle = Planner(o).Plan(problem);
  ASSERT_FALSE(sharp_gentle.used_fallback()) << sharp_gentle.BriefReport();
  EXPECT_GT(HardestBraking(sharp_gentle), -2.6);
  o.speed_ramp_deceleration = 0.0;
  Planner step(o);
  const PlanSummary hard = step.Plan(problem);
  ASSERT_FALSE(hard.used_fallback()) << hard.BriefReport();
  EXPECT_LT(HardestBraking(hard), HardestBraking(sharp_gentle) - 1.5);
}

TEST(Planner, AnEgoTooFastForACurveBrakesUniformly) {
  // 20 m/s, 50 m before a 90 deg turn of radius 20 m (cap 7.75 m/s) on an otherwise empty
  // road: already above the cap's 2 m/s^2 lead-in, the reference follows the one uniform
  // deceleration that meets the cap, not the lead-in from where the ego is (a step).
  const Polyline turn = LeftTurn(-10.0, 80.0, 100.0);
  PlanningProblem problem;
  problem.ego.x = 20.0;
  problem.ego.v = 20.0;
  problem.corridor = CorridorAlong(turn);
  problem.desired_speed_mps = 20.0;
  Planner planner(DeterministicPlanner());
  const PlanSummary s = planner.Plan(problem);
  ASSERT_FALSE(s.used_fallback()) << s.BriefReport();
  const double needed = (20.0 * 20.0 - 60.0) / (2.0 * 50.0);  // 3.4 m/s^2 to the arc's start
  EXPECT_GT(HardestBraking(s), -needed - 1.0) << "needed " << needed;
  // ... and it slows down for the turn: inside the arc (heading past 0.2 rad) within nuPlan's
  // comfortable lateral acceleration, v^2 / 20 m <= 4.89 m/s^2.
  int in_arc = 0;
  for (const TrajectoryPoint& p : s.execute)
    if (p.heading > 0.2) {
      ++in_arc;
      EXPECT_LT(p.v * p.v / 20.0, 4.89) << "x " << p.x << " v " << p.v;
    }
  EXPECT_GT(in_arc, 0);
  // The smooth solve (smooth_jerk_weight, the default) is feasible here: the curve cap is a
  // speed reference, and the smooth weight outweighs it. It is solved again sharp because its
  // tree turns harder than smooth_max_lateral_acceleration; without that retry the ego
  // enters the arc above nuPlan's comfortable lateral acceleration.
  EXPECT_TRUE(s.sharp_retry);
  PlannerOptions no_turn_retry = DeterministicPlanner();
  no_turn_retry.smooth_max_lateral_acceleration = 0.0;
  const PlanSummary smooth = Planner(no_turn_retry).Plan(problem);
  ASSERT_FALSE(smooth.used_fallback()) << smooth.BriefReport();
  EXPECT_FALSE(smooth.sharp_retry);
  double peak_lateral = 0.0;
  for (const TrajectoryPoint& p : smooth.execute)
    if (p.heading > 0.2) peak_lateral = std::max(peak_lateral, p.v * p.v / 20.0);
  EXPECT_GT(peak_lateral, 4.89);
}

// The limiter names what holds a returned plan: a car standing across the lane ahead, which
// the ego stops behind (no fallback: the stop is the plan); nothing on a free road; and
// nothing on a fallback, whose blocker says why.
TEST(Planner, TheLimiterNamesWhatHoldsAPlan) {
  PlannerOptions o;
  o.time_budget_s = 10.0;
  // A 3 m wide car standing 25 m ahead in a 3.5 m lane: no pass, the ego at 8 m/s stops.
  Planner stop_planner(o);
  const PlanSummary stop = stop_planner.Plan(OneAgentAhead(8.0, -10.0, 200.0, "standing", 4.5, 3.0, 25.0, 0.0));
  ASSERT_FALSE(stop.used_fallback()) << stop.BriefReport() << " " << stop.blocker.Describe();
  EXPECT_LT(stop.execute.back().v, 2.0);  // it slows from 8 m/s to a crawl behind the car
  EXPECT_EQ(stop.limiter.kind, "collision") << stop.limiter.DescribeLimit();
  EXPECT_EQ(stop.limiter.agent_id, "standing");
  EXPECT_EQ(stop.limiter.mode, 0);
  EXPECT_GT(stop.limiter.t_s, 0.0);
  EXPECT_LT(stop.limiter.amount, kLimiterMarginM);
  EXPECT_EQ(stop.limiter.DescribeLimit().rfind("collision with standing (mode 0) at ", 0), 0u) << stop.limiter.DescribeLimit();
  // The same car 300 m ahead: the plan keeps its speed, nothing holds it.
  Planner free_planner(o);
  const PlanSummary free = free_planner.Plan(OneAgentAhead(8.0, -10.0, 400.0, "far", 4.5, 3.0, 300.0, 0.0));
  ASSERT_FALSE(free.used_fallback()) << free.BriefReport();
  EXPECT_TRUE(free.limiter.kind.empty()) << free.limiter.DescribeLimit();
  EXPECT_EQ(free.limiter.DescribeLimit(), "");
  // A fallback has a blocker, no limiter.
  Planner blocked_planner(o);
  const PlanSummary blocked = blocked_planner.Plan(BlockedScene());
  ASSERT_TRUE(blocked.used_fallback());
  EXPECT_FALSE(blocked.blocker.kind.empty());
  EXPECT_TRUE(blocked.limiter.kind.empty());
}

// planner.hold_excused_stand: an ego at rest that wants to stay there, with a car driving
// head-on into it. Standing, the ego is excused (the car is to blame), so the QP has no
// collision row for it; moving, the ego would have to keep clear. With the option the QP
// holds those nodes standing by a speed row (v <= 0.9 stopped_speed_mps); without it, none.
TEST(Planner, AStandingEgoExcusedOnlyBecauseItStandsIsHeldThere) {
  PlanningProblem p = OneAgentAhead(0.0, -10.0, 200.0, "oncoming", 4.5, 1.8, 15.0, 0.0);
  p.desired_speed_mps = 0.0;
  p.forecast.agents[0].modes[0] = AgentAlongPath({{15.0, 0.0}, {-285.0, 0.0}}, 0.0, 5.0, 0.0, 5.0, 50, 0.1);
  auto hold_rows = [](const TreeQp& qp, double bound) {
    int n = 0;
    for (const TreeQpNode& node : qp.nodes)
      for (const SoftRow& row : node.soft) {
        StateRow only_v = StateRow::Zero();
        only_v(2) = 1.0;  // the state is x, y, v, heading, acceleration, steering (tree_qp.h)
        n += row.g == only_v && std::abs(row.h - bound) < 1e-12;
      }
    return n;
  };
  for (bool hold : {false, true}) {
    PlannerOptions o;
    o.time_budget_s = 10.0;
    o.hold_excused_stand = hold;
    Planner planner(o);
    const PlanSummary s = planner.Plan(p);
    ASSERT_FALSE(s.used_fallback()) << s.BriefReport() << " " << s.blocker.Describe();
    EXPECT_LT(s.execute.back().v, o.responsibility.stopped_speed_mps);  // it stays
    const int rows = hold_rows(planner.last_qp(), 0.9 * o.responsibility.stopped_speed_mps);
    if (hold) {
      EXPECT_GT(rows, 0);  // where the car's box reaches the ego's
    } else {
      EXPECT_EQ(rows, 0);
    }
  }
}

TEST(Problem, CorridorFromRouteConcatenatesLanes) {
  auto map = std::make_shared<Map>();
  LaneSegment l1, l2;
  l1.id = 1;
  l1.centerline = {{0, 0}, {10, 0}};
  l1.left_boundary = {{0, 1.75}, {10, 1.75}};
  l1.right_boundary = {{0, -1.75}, {10, -1.75}};
  l1.successors = {2};
  l2.id = 2;
  l2.centerline = {{10, 0}, {20, 0}};
  l2.left_boundary = {{10, 1.75}, {20, 1.75}};
  l2.right_boundary = {{10, -1.75}, {20, -1.75}};
  l2.predecessors = {1};
  map->lane_segments = {l1, l2};
  LaneGraph graph(map);
  const auto c = CorridorFromRoute(graph, {1, 2});
  ASSERT_TRUE(c.has_value());
  EXPECT_EQ(c->left_boundary.size(), 3u);
  EXPECT_NEAR(c->centerline.back().x, 20.0, 1e-12);
  EXPECT_FALSE(CorridorFromRoute(graph, {1, 99}).has_value());
}

// crossable_widening_m moves a boundary out only where a driver may cross it: a neighbour
// lane beyond it and a dashed or unpainted mark. Lane 1: dashed white to a left neighbour
// (moved 1 m), solid white to a right neighbour (kept); lane 2: unpainted to a right
// neighbour (moved), unpainted without a left neighbour, a kerb (kept); the junction lane 3
// takes the intersection widening (0.5 m) on both sides, not the crossable one.
TEST(Problem, CorridorFromRouteWidensOnlyCrossableBoundaries) {
  auto map = std::make_shared<Map>();
  auto lane = [](int64_t id, double x0) {
    LaneSegment l;
    l.id = id;
    l.centerline = {{x0, 0}, {x0 + 10, 0}};
    l.left_boundary = {{x0, 1.75}, {x0 + 10, 1.75}};
    l.right_boundary = {{x0, -1.75}, {x0 + 10, -1.75}};
    return l;
  };
  LaneSegment l1 = lane(1, 0), l2 = lane(2, 10), l3 = lane(3, 20);
  l1.successors = {2};
  l2.predecessors = {1};
  l2.successors = {3};
  l3.predecessors = {2};
  l1.left_mark_type = "DASHED_WHITE";
  l1.left_neighbor = 11;
  l1.right_mark_type = "SOLID_WHITE";
  l1.right_neighbor = 12;
  l2.right_neighbor = 13;  // marks "NONE" (unpainted) on both sides
  l3.is_intersection = true;
  l3.left_neighbor = 14;
  map->lane_segments = {l1, l2, l3};
  LaneGraph graph(map);
  const auto c = CorridorFromRoute(graph, {1, 2, 3}, 0.5, 1.0);
  ASSERT_TRUE(c.has_value());
  auto y_at = [](const Polyline& line, double x) {
    for (const Vec2& p : line)
      if (std::abs(p.x - x) < 1e-9) return p.y;
    return std::nan("");
  };
  EXPECT_NEAR(y_at(c->left_boundary, 0.0), 2.75, 1e-9);    // lane 1, dashed, a neighbour
  EXPECT_NEAR(y_at(c->right_boundary, 0.0), -1.75, 1e-9);  // lane 1, solid
  EXPECT_NEAR(y_at(c->right_boundary, 20.0), -2.75, 1e-9); // lane 2's end, unpainted, a neighbour
  EXPECT_NEAR(y_at(c->left_boundary, 30.0), 2.25, 1e-9);   // lane 3, the junction's widening
  EXPECT_NEAR(y_at(c->right_boundary, 30.0), -2.25, 1e-9);
  // Lane 2's left side: no neighbour, a kerb; its points are at x = 10 (after lane 1's end,
  // deduplicated only when equal) and 20.
  bool kerb_kept = false;
  for (const Vec2& p : c->left_boundary) kerb_kept = kerb_kept || (std::abs(p.x - 20.0) < 1e-9 && std::abs(p.y - 1.75) < 1e-9);
  EXPECT_TRUE(kerb_kept);
  // Without the widening the boundaries are the lanes' own (and the junction's).
  const auto plain = CorridorFromRoute(graph, {1, 2, 3}, 0.5, 0.0);
  ASSERT_TRUE(plain.has_value());
  EXPECT_NEAR(y_at(plain->left_boundary, 0.0), 1.75, 1e-9);
  EXPECT_NEAR(y_at(plain->right_boundary, 20.0), -1.75, 1e-9);
  EXPECT_TRUE(CrossableMark("DOUBLE_DASH_YELLOW"));
  EXPECT_FALSE(CrossableMark("DOUBLE_SOLID_YELLOW"));
  EXPECT_FALSE(CrossableMark("DASH_SOLID_WHITE"));
}

}  // namespace
}  // namespace cogdrive::planner
