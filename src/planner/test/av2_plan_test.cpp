// The planner on real Argoverse 2 scenes (../shared/data), with constant-velocity forecasts:
// what `cogdrive plan SCENE --t 49 --predictor constant-velocity` does. Runs in the single
// test binary (it needs cogdrive::io and cogdrive::predict besides the planner).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "cogdrive/io/dataset.h"
#include "cogdrive/map/polyline.h"
#include "cogdrive/planner/planner.h"
#include "cogdrive/planner/safety.h"
#include "cogdrive/planner/scenario_problem.h"
#include "cogdrive/predict/predictor.h"
#include "test_data.h"

namespace cogdrive::planner {
namespace {

class Av2PlanTest : public ::testing::TestWithParam<const char*> {};

TEST_P(Av2PlanTest, PlansAtStep49WithConstantVelocityForecasts) {
  const std::string dir = cogdrive::testing::Av2Dir(GetParam());
  if (!std::filesystem::exists(dir)) GTEST_SKIP() << "no shared data at " << dir;
  const Scenario scene = io::ReadScene(dir);
  const int step = 49;
  ASSERT_LT(step, scene.num_observed);
  ScenarioProblemOptions po;
  const std::vector<std::string> ids = NearbyAgents(scene, step, po);
  for (const std::string& id : ids) EXPECT_NE(id, "AV");
  auto predictor = predict::MakePredictor("constant-velocity");
  PlannerOptions o;
  o.time_budget_s = 10.0;  // deterministic: no time-budget fallback in tests
  o.max_sqp_iterations = 20;
  JointForecast forecast;
  if (!ids.empty()) forecast = predictor->Predict({&scene, step, ids, o.horizon_steps, {}});
  std::string why;
  const auto problem = ProblemFromScenario(scene, step, forecast, po, &why);
  ASSERT_TRUE(problem.has_value()) << why;
  std::string invalid;
  ASSERT_TRUE(problem->IsValid(&invalid)) << invalid;
  // The reference path comes from the map, starting near the ego (not its logged future).
  const Vec2 ego{problem->ego.x, problem->ego.y};
  EXPECT_LT(cogdrive::Project(problem->corridor.centerline, ego).distance, 5.0);
  EXPECT_GE(problem->desired_speed_mps, 3.0);
  EXPECT_LE(problem->desired_speed_mps, 15.0);

  Planner planner(o);
  const PlanSummary s = planner.Plan(*problem);
  SCOPED_TRACE(s.BriefReport());
  ASSERT_EQ(s.execute.size(), static_cast<size_t>(o.horizon_steps + 1));
  EXPECT_TRUE(AllFinite(s.execute));
  for (const auto& b : s.tree.branches) EXPECT_TRUE(AllFinite(b.states));
  EXPECT_NEAR(s.execute[0].x, problem->ego.x, 1e-9);
  EXPECT_NEAR(s.execute[0].y, problem->ego.y, 1e-9);
  // Every dynamic limit on every returned path, plan or fallback.
  for (size_t b = 0; b < s.tree.branches.size(); ++b) {
    const LimitReport lr = CheckLimits(s.tree.Path(static_cast<int>(b)), o.limits, o.geometry);
    EXPECT_TRUE(lr.within_limits) << "branch " << b << ": " << lr.first_violation;
  }
  EXPECT_TRUE(CheckLimits(s.execute, o.limits, o.geometry).within_limits);
  if (!s.used_fallback()) {
    EXPECT_TRUE(s.verified_safe);
    EXPECT_TRUE(std::isfinite(s.cost));
    const SafetyReport r = SafetyCheck(s.execute, problem->forecast, o.geometry);
    EXPECT_TRUE(r.collision_free) << r.min_clearance_m;
    EXPECT_GE(s.margins.corridor_m, 0.0);
  } else {
    // A fallback says whether it passed the checks, and truthfully.
    EXPECT_EQ(s.verified_safe,
              SafetyCheck(s.execute, problem->forecast, o.geometry).collision_free &&
                  CheckLimits(s.execute, o.limits, o.geometry).within_limits);
  }
}

TEST(TargetSpeed, TheLaneSpeedLimitIsTheCeilingWhereTheMapHasOne) {
  ScenarioProblemOptions o;  // [8, 15] without a limit, [3, limit] with one
  LaneSegment lane;
  std::string source;
  EXPECT_DOUBLE_EQ(TargetSpeed(-1.0, 25.0, &lane, o, &source), 15.0);  // AV2: no limit
  EXPECT_EQ(source, "ego speed");
  EXPECT_DOUBLE_EQ(TargetSpeed(-1.0, 1.0, nullptr, o), 8.0);  // pulling away: the default cruise
  EXPECT_DOUBLE_EQ(TargetSpeed(-1.0, 11.0, nullptr, o), 11.0);
  lane.speed_limit_mps = 13.9;  // a SUMO town lane: the floor is min_auto_speed_mps there
  EXPECT_DOUBLE_EQ(TargetSpeed(-1.0, 1.0, &lane, o), 3.0);
  lane.speed_limit_mps = 27.8;  // a SUMO motorway lane
  EXPECT_DOUBLE_EQ(TargetSpeed(-1.0, 25.0, &lane, o, &source), 25.0);  // keeps its speed
  EXPECT_EQ(source, "speed limit");
  EXPECT_DOUBLE_EQ(TargetSpeed(-1.0, 31.0, &lane, o), 27.8);             // eases to the limit
  lane.speed_limit_mps = 2.0;                                          // below the minimum
  EXPECT_DOUBLE_EQ(TargetSpeed(-1.0, 5.0, &lane, o), 2.0);
  o.use_speed_limits = false;
  EXPECT_DOUBLE_EQ(TargetSpeed(-1.0, 25.0, &lane, o, &source), 15.0);
  EXPECT_EQ(source, "ego speed");
  EXPECT_DOUBLE_EQ(TargetSpeed(6.0, 25.0, &lane, o, &source), 6.0);  // a given target wins
  EXPECT_EQ(source, "given");
}

INSTANTIATE_TEST_SUITE_P(Scenes, Av2PlanTest, ::testing::ValuesIn(cogdrive::testing::kAv2Ids),
                         [](const auto& info) { return std::string(info.param).substr(0, 8); });

}  // namespace
}  // namespace cogdrive::planner
