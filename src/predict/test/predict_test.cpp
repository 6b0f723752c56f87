// Baseline predictors: constant velocity reproduces straight-line motion exactly; lane
// following on a hand-built fork gives both branches; registry and request errors.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <vector>

#include "cogdrive/core/error.h"
#include "cogdrive/map/lane_graph.h"
#include "cogdrive/map/map.h"
#include "cogdrive/predict/baselines.h"
#include "cogdrive/predict/predictor.h"
#include "cogdrive/predict/parked.h"
#include "cogdrive/predict/route_completion.h"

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

TEST(Baselines, ForecastBoxesAreTheBoxesTheChecksUse) {
  // No size in the data (AV2): the type's box of core AgentBoxSize, the one the sim's
  // collision metric uses; a size in the data (INTERACTION, generated) is kept.
  for (ObjectType type : {ObjectType::kVehicle, ObjectType::kPedestrian, ObjectType::kCyclist, ObjectType::kBus,
                          ObjectType::kStatic}) {
    Scenario s = StraightScene({0.0, 0.0}, {1.0, 0.0}, type);
    const BoxSize box = AgentBoxSize(s.tracks[0]);
    for (const char* name : {"constant-velocity", "lane-following"}) {
      const JointForecast f = MakePredictor(name)->Predict(RequestFor(s));
      ASSERT_EQ(f.agents.size(), 1u);
      EXPECT_EQ(f.agents[0].length_m, box.length_m) << name << " " << static_cast<int>(type);
      EXPECT_EQ(f.agents[0].width_m, box.width_m) << name << " " << static_cast<int>(type);
    }
    s.tracks[0].length_m = 3.3;
    s.tracks[0].width_m = 1.1;
    const JointForecast f = MakePredictor("constant-velocity")->Predict(RequestFor(s));
    EXPECT_EQ(f.agents[0].length_m, 3.3);
    EXPECT_EQ(f.agents[0].width_m, 1.1);
  }
  EXPECT_EQ(AgentBoxSize(StraightScene({0, 0}, {1, 0}, ObjectType::kPedestrian).tracks[0]).length_m, 0.7);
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

namespace cogdrive::predict {
namespace {

// K modes of T steps for agent `id`, mode k ending at ends[k] (straight from the origin).
AgentForecastTrack ModesEndingAt(const std::string& id, const std::vector<Vec2>& ends, int steps = 10) {
  AgentForecastTrack a;
  a.id = id;
  for (const Vec2& e : ends) {
    std::vector<ForecastState> mode;
    for (int t = 1; t <= steps; ++t) mode.push_back({e.x * t / steps, e.y * t / steps, 0.0, 0.1 * t, 0.0, 0.1 * t});
    a.modes.push_back(mode);
  }
  return a;
}

TEST(RouteCompletion, ReplacesTheLeastProbableModesByRoutesNoModeReaches) {
  JointForecast f;
  f.mode_probabilities = {0.3, 0.25, 0.2, 0.1, 0.1, 0.05};
  const std::vector<Vec2> straight = {{15, 0}, {14, 0}, {13, 0}, {12, 0}, {11, 0}, {10, 0}};
  f.agents = {ModesEndingAt("a", straight), ModesEndingAt("ego", straight), ModesEndingAt("far", straight)};
  JointForecast routes;
  routes.mode_probabilities = {0.5, 0.3, 0.2};
  // Route 0 ends 0.5 m from a mode (not missing), 1 turns left, 2 turns right.
  routes.agents = {ModesEndingAt("a", {{12.5, 0}, {8, 8}, {8, -8}}), ModesEndingAt("ego", {{8, 8}, {8, 8}, {8, 8}})};
  const JointForecast before = f;
  CompleteWithRoutes(routes, {2, 1.0}, "ego", &f);
  // The left turn (more probable) takes the least probable mode 5, the right turn the next
  // (mode 3: 0.1, before mode 4 in a tie); probabilities unchanged.
  EXPECT_EQ(f.mode_probabilities, before.mode_probabilities);
  EXPECT_NEAR(f.agents[0].modes[5].back().y, 8.0, 1e-12);
  EXPECT_NEAR(f.agents[0].modes[3].back().y, -8.0, 1e-12);
  for (int k : {0, 1, 2, 4}) EXPECT_NEAR(f.agents[0].modes[k].back().x, before.agents[0].modes[k].back().x, 0.0) << k;
  EXPECT_NEAR(f.agents[0].modes[5][4].cov_xx, 0.5, 1e-12);  // the route's states, covariance too
  // The planning ego keeps its own modes; an agent the routes lack stays as it was.
  for (int k = 0; k < 6; ++k) {
    EXPECT_NEAR(f.agents[1].modes[k].back().y, 0.0, 0.0) << k;
    EXPECT_NEAR(f.agents[2].modes[k].back().y, 0.0, 0.0) << k;
  }
  // A threshold beyond every route's distance, or M = 0: nothing changes.
  JointForecast g = before;
  CompleteWithRoutes(routes, {2, 20.0}, "ego", &g);
  CompleteWithRoutes(routes, {0, 1.0}, "ego", &g);
  for (int k = 0; k < 6; ++k) EXPECT_NEAR(g.agents[0].modes[k].back().y, 0.0, 0.0) << k;
  // Never the most probable mode: a single-mode forecast stays as it is.
  JointForecast one;
  one.mode_probabilities = {1.0};
  one.agents = {ModesEndingAt("a", {{15, 0}})};
  CompleteWithRoutes(routes, {3, 1.0}, "", &one);
  EXPECT_NEAR(one.agents[0].modes[0].back().y, 0.0, 0.0);
}

// A predictor whose six modes all go straight on, completed with lane-following's routes on
// the fork: the left branch appears in place of its least probable mode.
TEST(RouteCompletion, TheWrapperAddsTheForksOtherBranch) {
  class Straight : public Predictor {
   public:
    std::string Name() const override { return "straight"; }
    int MaxHorizonSteps() const override { return 50; }
    JointForecast Predict(const PredictionRequest& r) override {
      JointForecast f;
      f.dt_s = 0.1;
      f.origin_step = r.current_step;
      f.mode_probabilities = {0.3, 0.2, 0.2, 0.1, 0.1, 0.1};
      const AgentState& s = r.scenario->tracks[0].states[r.current_step];
      AgentForecastTrack a = ModesEndingAt("a", {{0, 0}, {0, 0}, {0, 0}, {0, 0}, {0, 0}, {0, 0}}, r.horizon_steps);
      for (int k = 0; k < 6; ++k)
        for (int t = 0; t < r.horizon_steps; ++t) {
          a.modes[k][t].x = s.x + (4.0 + 0.2 * k) * 0.1 * (t + 1);
          a.modes[k][t].y = s.y;
        }
      f.agents.push_back(a);
      return f;
    }
  };
  Scenario s = StraightScene({-14.5, 0.4}, {5.0, 0.0}, ObjectType::kVehicle, 100, 50);
  s.map = ForkMap();
  std::unique_ptr<Predictor> completed = WithLaneRoutes(std::make_unique<Straight>(), {1, 1.0});
  EXPECT_EQ(completed->Name(), "straight+routes");
  EXPECT_EQ(completed->MaxHorizonSteps(), 50);
  const JointForecast f = completed->Predict(RequestFor(s));
  std::string why;
  ASSERT_TRUE(f.IsValid(&why)) << why;
  int left = 0;
  for (const auto& mode : f.agents[0].modes) left += mode.back().y > 2.0;
  EXPECT_EQ(left, 1);
  EXPECT_GT(f.agents[0].modes[3].back().y + f.agents[0].modes[4].back().y + f.agents[0].modes[5].back().y, 2.0);
  EXPECT_THROW(WithLaneRoutes(std::make_unique<Straight>(), {-1, 1.0}), ConfigError);
  EXPECT_EQ(WithLaneRoutes(std::make_unique<Straight>(), {0, 1.0})->Name(), "straight");  // off: the predictor itself
}

// A car standing 2.5 m beside the lane's centre through its history is parked: its moving
// modes become its pose. The same car on the centre (queued), one that moved, one seen
// standing for too short a time, a pedestrian, the planning ego and a scene without a map
// keep their forecasts.
TEST(ParkedVehicles, ACarStandingBesideTheLaneStaysAndAQueuedOneKeepsItsModes) {
  class Spread : public Predictor {  // six modes leaving each agent's place along +x
   public:
    std::string Name() const override { return "spread"; }
    JointForecast Predict(const PredictionRequest& r) override {
      JointForecast f;
      f.dt_s = 0.1;
      f.origin_step = r.current_step;
      f.mode_probabilities = {0.5, 0.2, 0.1, 0.1, 0.05, 0.05};
      for (const Track& t : r.scenario->tracks) {
        const AgentState& s = t.states[r.current_step];
        AgentForecastTrack a = ModesEndingAt(t.id, {{0, 0}, {2, 0}, {4, 0}, {6, 0}, {8, 0}, {10, 0}}, r.horizon_steps);
        for (auto& mode : a.modes)
          for (ForecastState& st : mode) st.x += s.x, st.y += s.y;
        a.modes[2][3].cov_xx = 7.0;  // marks a moving mode's covariance
        f.agents.push_back(a);
      }
      return f;
    }
  };
  Scenario s = StraightScene({5.0, 2.5}, {0.0, 0.0}, ObjectType::kVehicle, 100, 50);
  s.tracks[0].id = "parked";
  s.focal_track_id = "parked";
  auto add = [&](const std::string& id, Vec2 p, Vec2 v, ObjectType type) {
    Track t = StraightScene(p, v, type, 100, 50).tracks[0];
    t.id = id;
    s.tracks.push_back(t);
  };
  add("queued", {12.0, 0.2}, {0.0, 0.0}, ObjectType::kVehicle);
  add("rolled", {12.0, 3.0}, {0.0, 0.0}, ObjectType::kVehicle);
  for (int k = 0; k < 30; ++k) s.tracks.back().states[k].x -= 0.02 * (30 - k);  // crept 0.6 m
  add("late", {50.0, 3.0}, {0.0, 0.0}, ObjectType::kVehicle);
  for (int k = 0; k < 25; ++k) s.tracks.back().states[k].valid = false;  // seen 2.5 s of 3
  add("walker", {15.0, 2.5}, {0.0, 0.0}, ObjectType::kPedestrian);
  add("ego", {40.0, 2.5}, {0.0, 0.0}, ObjectType::kVehicle);
  s.map = ForkMap();
  PredictionRequest r{&s, 49, {}, 10, "ego"};
  const ParkedOptions on{true};
  const LaneGraph graph(s.map);
  const JointForecast raw = Spread().Predict(r);
  JointForecast direct = raw;
  EXPECT_EQ(KeepParked(r, on, graph, &direct), std::vector<std::string>{"parked"});
  std::unique_ptr<Predictor> kept = WithParkedVehicles(std::make_unique<Spread>(), on);
  EXPECT_EQ(kept->Name(), "spread+parked");
  const JointForecast f = kept->Predict(r);
  EXPECT_NEAR(direct.agents[0].modes[5].back().x, f.agents[0].modes[5].back().x, 0.0);  // the wrapper is the rule
  std::string why;
  ASSERT_TRUE(f.IsValid(&why)) << why;
  EXPECT_EQ(f.mode_probabilities, raw.mode_probabilities);
  for (const ForecastState& st : f.agents[0].modes[5]) {
    EXPECT_NEAR(st.x, 5.0, 1e-12);
    EXPECT_NEAR(st.y, 2.5, 1e-12);
  }
  // Every mode takes the covariances of the mode ending nearest the pose (mode 0 here).
  EXPECT_NEAR(f.agents[0].modes[2][3].cov_xx, raw.agents[0].modes[0][3].cov_xx, 0.0);
  for (size_t a = 1; a < f.agents.size(); ++a)
    EXPECT_NEAR(f.agents[a].modes[5].back().x, raw.agents[a].modes[5].back().x, 0.0) << f.agents[a].id;
  // A non-finite speed is never taken for standing.
  Scenario nan_speed = s;
  nan_speed.tracks[0].states[20].vx = std::nan("");
  JointForecast g = raw;
  EXPECT_TRUE(KeepParked({&nan_speed, 49, {}, 10, "ego"}, on, graph, &g).empty());
  s.map = nullptr;
  EXPECT_TRUE(KeepParked(r, on, graph, &g).empty());
  EXPECT_EQ(WithParkedVehicles(std::make_unique<Spread>(), {})->Name(), "spread");  // off: the predictor itself
  ParkedOptions bad = on;
  bad.max_speed_mps = -1.0;
  EXPECT_THROW(WithParkedVehicles(std::make_unique<Spread>(), bad), ConfigError);
}

}  // namespace
}  // namespace cogdrive::predict
