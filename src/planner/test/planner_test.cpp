// Planner on small constructed scenes (see scenes.h), for both QP backends where it matters.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "cogdrive/core/error.h"
#include "cogdrive/map/lane_graph.h"
#include "cogdrive/planner/planner.h"
#include "cogdrive/planner/safety.h"
#include "cogdrive/planner/scenes.h"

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

TEST(Planner, TimeBudgetFallsBackToShiftedPreviousPlan) {
  PlannerOptions o;
  o.time_budget_s = 1e-9;  // no cycle can finish in time
  Planner planner(o);
  const PlanSummary s0 = planner.Plan(CrossingScene());
  EXPECT_EQ(s0.status, PlanStatus::kFallbackTimeBudget);
  EXPECT_EQ(s0.fallback, FallbackKind::kMaxBraking);  // no previous plan yet
  EXPECT_TRUE(s0.verified_safe) << s0.BriefReport();
  // Next cycle, 0.1 s later, the ego where the fallback put it: the previous trajectory,
  // shifted, is re-checked against the new forecast and reused.
  PlanningProblem next = CrossingScene(50, 0.1);
  const TrajectoryPoint& p = s0.execute[1];
  next.ego = {p.x, p.y, p.v, p.heading, p.acceleration, p.steering};
  const PlanSummary s1 = planner.Plan(next);
  EXPECT_EQ(s1.status, PlanStatus::kFallbackTimeBudget);
  EXPECT_EQ(s1.fallback, FallbackKind::kPreviousPlan) << s1.BriefReport();
  EXPECT_TRUE(s1.verified_safe);
  EXPECT_TRUE(AllFinite(s1.execute));
  ASSERT_GE(s1.execute.size(), 2u);
  EXPECT_NEAR(s1.execute[0].x, s0.execute[1].x, 1e-12);
  EXPECT_NEAR(s1.execute.back().t, o.horizon_steps * o.dt_s, 1e-9);
  EXPECT_TRUE(SafetyCheck(s1.execute, next.forecast, o.geometry).collision_free);
  ExpectWithinLimits(s1.execute, o);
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

TEST(Planner, EveryLimitHoldsOnTheBenchmarkScene) {
  PlannerOptions o;
  o.time_budget_s = 10.0;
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

TEST(Planner, PrunesRareModesAndMergesDuplicates) {
  PlanningProblem problem = CrossingScene();
  // Mode 2: a copy of mode 1 ("go"); mode 3: a rare mode (p = 0.01).
  auto& modes = problem.forecast.agents[0].modes;
  modes.push_back(modes[1]);
  modes.push_back(modes[0]);
  for (ForecastState& st : modes[3]) st.x += 3.0;
  problem.forecast.mode_probabilities = {0.45, 0.3, 0.24, 0.01};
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

TEST(Safety, CircleClearanceByHand) {
  // Ego 4.8 x 1.9 at the origin heading +x; an identical box 10 m ahead. Closest circles:
  // ego front (1.2, 0) and agent rear (8.8, 0): 7.6 - 2 * hypot(1.2, 0.95) = 4.5765 m.
  JointForecast f;
  f.mode_probabilities = {1.0};
  AgentForecastTrack a;
  a.length_m = 4.8;
  a.width_m = 1.9;
  a.modes = {{ForecastState{10.0, 0.0, 0.0}}};
  f.agents = {a};
  Trajectory t = {TrajectoryPoint{}};
  const SafetyReport r = SafetyCheck(t, f, EgoGeometry{});
  EXPECT_NEAR(r.min_clearance_m, 7.6 - 2 * std::hypot(1.2, 0.95), 1e-12);
  EXPECT_TRUE(r.collision_free);
  f.agents[0].modes[0][0].x = 4.0;  // 2.8 - 3.06 < 0
  EXPECT_FALSE(SafetyCheck(t, f, EgoGeometry{}).collision_free);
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

}  // namespace
}  // namespace cogdrive::planner
