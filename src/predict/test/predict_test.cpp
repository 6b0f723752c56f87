// Baseline predictors: constant velocity reproduces straight-line motion exactly; lane
// following on a hand-built fork gives both branches; registry and request errors.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <vector>

#include "cogdrive/core/error.h"
#include "cogdrive/map/map.h"
#include "cogdrive/predict/baselines.h"
#include "cogdrive/predict/predictor.h"

namespace cogdrive::predict {
namespace {

// A scene of `steps` steps (dt 0.1 s, `observed` observed) with one track moving from p0 at a
// constant velocity v; the track's vx, vy hold v.
Scenario StraightScene(Vec2 p0, Vec2 v, ObjectType type = ObjectType::kVehicle, int steps = 110,
                       int observed = 50) {
  Scenario s;
  s.id = "straight";
  s.dt_s = 0.1;
  s.num_timesteps = steps;
  s.num_observed = observed;
  s.focal_track_id = "a";
  Track t;
  t.id = "a";
  t.type = type;
  t.category = TrackCategory::kFocal;
  for (int k = 0; k < steps; ++k) {
    const Vec2 p = p0 + (k * s.dt_s) * v;
    t.states.push_back({true, p.x, p.y, std::atan2(v.y, v.x), v.x, v.y});
  }
  s.tracks.push_back(t);
  return s;
}

PredictionRequest RequestFor(const Scenario& s) {
  return {&s, s.num_observed - 1, {s.focal_track_id}, s.num_timesteps - s.num_observed};
}

TEST(ConstantVelocity, ReproducesAStraightLineExactly) {
  const Scenario s = StraightScene({3.0, -1.0}, {2.0, 1.0});
  ConstantVelocityPredictor cv;
  const JointForecast f = cv.Predict(RequestFor(s));
  ASSERT_EQ(f.NumModes(), 1);
  EXPECT_DOUBLE_EQ(f.mode_probabilities[0], 1.0);
  EXPECT_EQ(f.origin_step, 49);
  ASSERT_EQ(f.agents.size(), 1u);
  ASSERT_EQ(f.NumSteps(), 60);
  for (int t = 0; t < 60; ++t) {
    const AgentState& gt = s.tracks[0].states[50 + t];
    EXPECT_NEAR(f.agents[0].modes[0][t].x, gt.x, 1e-9) << t;
    EXPECT_NEAR(f.agents[0].modes[0][t].y, gt.y, 1e-9) << t;
    EXPECT_NEAR(f.agents[0].modes[0][t].heading, std::atan2(1.0, 2.0), 1e-12);
  }
}

TEST(ConstantVelocity, UsesThePositionDifferenceWhenTheVelocityIsInvalid) {
  Scenario s = StraightScene({0, 0}, {1.0, 0.0});
  s.tracks[0].states[49].vx = std::nan("");
  ConstantVelocityPredictor cv;
  const JointForecast f = cv.Predict(RequestFor(s));
  // Last position (4.9, 0); difference velocity (1, 0) m/s; step 0 is 0.1 s later.
  EXPECT_NEAR(f.agents[0].modes[0][0].x, 5.0, 1e-9);
  EXPECT_NEAR(f.agents[0].modes[0][59].x, 10.9, 1e-9);
}

TEST(ConstantVelocity, ExtrapolatesAcrossAGapBeforeTheCurrentStep) {
  Scenario s = StraightScene({0, 0}, {1.0, 0.0});
  s.tracks[0].states[48].valid = false;
  s.tracks[0].states[49].valid = false;
  ConstantVelocityPredictor cv;
  const JointForecast f = cv.Predict(RequestFor(s));
  // From step 47 (x = 4.7): step 0 of the forecast is step 50, 0.3 s later.
  EXPECT_NEAR(f.agents[0].modes[0][0].x, 5.0, 1e-9);
}

TEST(ConstantVelocity, CovarianceFollowsTheDocumentedModel) {
  const Scenario s = StraightScene({0, 0}, {1.0, 0.0});
  ConstantVelocityPredictor cv;
  const JointForecast f = cv.Predict(RequestFor(s));
  // tau = 1 s (step 9): sigma_long = 0.3 + 0.1 = 0.4, sigma_lat = 0.3 + 0.05 = 0.35; heading 0.
  const ForecastState& st = f.agents[0].modes[0][9];
  EXPECT_NEAR(st.cov_xx, 0.16, 1e-12);
  EXPECT_NEAR(st.cov_yy, 0.1225, 1e-12);
  EXPECT_NEAR(st.cov_xy, 0.0, 1e-12);
  EXPECT_GT(f.agents[0].modes[0][59].cov_xx, st.cov_xx);
}

TEST(Predictor, OneSpecMakesABuiltInOrAModelAndOneClampSetsTheHorizon) {
  // A name makes the registered built-in; the model's device and threads do not matter there.
  EXPECT_EQ(MakePredictor(PredictorSpec{"lane-following", "", "cuda", 8})->Name(), "lane-following");
  EXPECT_THROW(MakePredictor(PredictorSpec{"no-such"}), ConfigError);
  // A checkpoint needs the model library's factory: this test binary has none.
  ASSERT_FALSE(CheckpointsSupported());
  try {
    MakePredictor(PredictorSpec{"", "models/cogdrive.pt"});
    ADD_FAILURE() << "a checkpoint made without model support";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("--model: no model support"), std::string::npos) << e.what();
  }
  struct Short : ConstantVelocityPredictor {
    int MaxHorizonSteps() const override { return 30; }
  } short_horizon;
  EXPECT_EQ(ClampHorizon(short_horizon, 60), 30);
  EXPECT_EQ(ClampHorizon(short_horizon, 20), 20);
  EXPECT_EQ(ClampHorizon(ConstantVelocityPredictor{}, 60), 60);  // 0: any horizon
}

TEST(Predictor, MalformedRequestsThrow) {
  const Scenario s = StraightScene({0, 0}, {1, 0});
  ConstantVelocityPredictor cv;
  EXPECT_THROW(cv.Predict(PredictionRequest{}), Error);
  PredictionRequest bad_step = RequestFor(s);
  bad_step.current_step = 110;
  EXPECT_THROW(cv.Predict(bad_step), Error);
  PredictionRequest bad_track = RequestFor(s);
  bad_track.track_ids = {"nobody"};
  EXPECT_THROW(cv.Predict(bad_track), Error);
}

TEST(Registry, MakesTheBaselinesAndRefusesUnknownNames) {
  EXPECT_EQ(MakePredictor("constant-velocity")->Name(), "constant-velocity");
  EXPECT_EQ(MakePredictor("lane-following")->Name(), "lane-following");
  try {
    MakePredictor("oracle");
    FAIL() << "no throw";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("lane-following"), std::string::npos) << e.what();
  }
  EXPECT_EQ(PredictorNames().size(), 2u);
}

// The fork (lanes run left to right):
//
//                         lane 3 (left turn) .-'' (40,12)
//   lane 1              .-'
//   (0,0) ---------> (20,0) ---------------------> (60,0)   lane 2 (straight on)
//
std::shared_ptr<const Map> ForkMap() {
  auto map = std::make_shared<Map>();
  LaneSegment l1, l2, l3;
  l1.id = 1;
  l1.centerline = {{0, 0}, {10, 0}, {20, 0}};
  l1.successors = {2, 3};
  l2.id = 2;
  l2.centerline = {{20, 0}, {40, 0}, {60, 0}};
  l3.id = 3;
  l3.centerline = {{20, 0}, {27, 1}, {33, 4}, {40, 12}, {44, 22}};
  map->lane_segments = {l1, l2, l3};
  return map;
}

TEST(LaneFollowing, AFork_GivesBothBranches) {
  // At (10, 0.4) heading +x at 5 m/s; 5 s horizon: 25 m at constant speed, past the fork.
  Scenario s = StraightScene({-14.5, 0.4}, {5.0, 0.0}, ObjectType::kVehicle, 100, 50);
  s.map = ForkMap();
  LaneFollowingPredictor lf;
  const JointForecast f = lf.Predict(RequestFor(s));
  ASSERT_EQ(f.NumModes(), 6);
  bool straight = false, left = false;
  for (const auto& mode : f.agents[0].modes) {
    const ForecastState& end = mode.back();
    if (std::abs(end.y) < 0.3 && end.x > 30) straight = true;
    if (end.y > 2.0) left = true;
  }
  EXPECT_TRUE(straight);
  EXPECT_TRUE(left);
  // Candidates: 2 routes (prior 1/2 each) x 3 profiles (constant 1/2, accelerate 1/4,
  // decelerate 1/4). Braking at 1.5 m/s^2 stops after 8.3 m, before the fork, so both
  // braking candidates coincide and merge (1/8 + 1/8). Ranked: constant straight 1/4,
  // constant left 1/4, braking 1/4, accelerate straight 1/8, accelerate left 1/8, then one
  // padding mode (the best candidate again) with probability 0.
  const std::vector<double> expected{0.25, 0.25, 0.25, 0.125, 0.125, 0.0};
  for (int k = 0; k < 6; ++k) EXPECT_NEAR(f.mode_probabilities[k], expected[k], 1e-9) << k;
  // Constant speed straight on: s = 10 + 25 m on the route, the 0.4 m lateral offset decayed
  // to 0.4 exp(-5 / 2).
  const ForecastState& end0 = f.agents[0].modes[0].back();
  EXPECT_NEAR(end0.x, 35.0, 1e-9);
  EXPECT_NEAR(end0.y, 0.4 * std::exp(-2.5), 1e-9);
  EXPECT_NEAR(f.agents[0].modes[5].back().x, end0.x, 0.0);  // the padding repeats mode 0
}

TEST(LaneFollowing, AgentsWithoutALaneFallBackToConstantVelocity) {
  Scenario s = StraightScene({0, 30}, {1.2, 0.5}, ObjectType::kPedestrian);
  s.map = ForkMap();
  LaneFollowingPredictor lf;
  const JointForecast f = lf.Predict(RequestFor(s));
  ASSERT_EQ(f.NumModes(), 6);
  // The most probable fallback mode (straight, constant speed) is the constant-velocity one.
  for (int t = 0; t < 60; ++t) {
    EXPECT_NEAR(f.agents[0].modes[0][t].x, s.tracks[0].states[50 + t].x, 1e-9);
    EXPECT_NEAR(f.agents[0].modes[0][t].y, s.tracks[0].states[50 + t].y, 1e-9);
  }
  for (int k = 1; k < 6; ++k) EXPECT_LE(f.mode_probabilities[k], f.mode_probabilities[k - 1]);
}

TEST(LaneFollowing, AStoppedAgentMergesDuplicatesAndPadsWithProbabilityZero) {
  Scenario s = StraightScene({0, 30}, {0.0, 0.0}, ObjectType::kPedestrian);
  LaneFollowingPredictor lf;  // no map: fallback
  const JointForecast f = lf.Predict(RequestFor(s));
  ASSERT_EQ(f.NumModes(), 6);
  // Standing still, the constant and braking profiles of the three turn variants coincide:
  // one candidate with 1/2 + 1/4 of the mass; accelerating from rest straight (1/4 * 1/2),
  // left and right (1/4 * 1/4 each) stay apart; two padding modes with probability 0.
  const std::vector<double> expected{0.75, 0.125, 0.0625, 0.0625, 0.0, 0.0};
  for (int k = 0; k < 6; ++k) EXPECT_NEAR(f.mode_probabilities[k], expected[k], 1e-12) << k;
}

TEST(LaneFollowing, StaticObjectsStayPut) {
  // A `static` object with a small (noise) velocity on a lane: every mode holds its last
  // observed position; the fallback's accelerate profile would have moved it 12.5 m in 5 s.
  Scenario s = StraightScene({0, 0}, {0.3, 0.0}, ObjectType::kStatic);
  s.map = ForkMap();
  LaneFollowingPredictor lf;
  const JointForecast f = lf.Predict(RequestFor(s));
  const AgentState& last = s.tracks[0].states[49];
  for (int k = 0; k < f.NumModes(); ++k)
    for (const ForecastState& st : f.agents[0].modes[k]) {
      EXPECT_DOUBLE_EQ(st.x, last.x);
      EXPECT_DOUBLE_EQ(st.y, last.y);
    }
  EXPECT_DOUBLE_EQ(f.mode_probabilities[0], 1.0);
}

TEST(LaneFollowing, InvalidOptionsNameTheField) {
  LaneFollowingOptions o;
  o.speed_profiles[1].prior = 0.0;
  std::string why;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("speed_profiles[1].prior"), std::string::npos) << why;
  EXPECT_THROW(LaneFollowingPredictor{o}, ConfigError);
}

}  // namespace
}  // namespace cogdrive::predict
