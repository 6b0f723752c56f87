#include <gtest/gtest.h>

#include "cogdrive/predict/baselines.h"
#include "cogdrive/predict/scene_prediction.h"

namespace cogdrive::predict {
namespace {

// Two tracks, 10 steps (4 observed): "a" along x at 1 m/s, "b" parked at (0, 5).
Scenario TwoTracks() {
  Scenario s;
  s.id = "two";
  s.dt_s = 0.1;
  s.num_timesteps = 10;
  s.num_observed = 4;
  s.focal_track_id = "a";
  s.timestamps_ns.resize(10);
  Track a, b;
  a.id = "a";
  b.id = "b";
  for (int k = 0; k < 10; ++k) {
    a.states.push_back({true, 0.1 * k, 0.0, 0.0, 1.0, 0.0});
    b.states.push_back({true, 0.0, 5.0, 0.0, 0.0, 0.0});
  }
  s.tracks = {a, b};
  return s;
}

TEST(WithForecastFuture, ReplacesTheFutureByTheModeAndEndsWithTheForecast) {
  const Scenario scene = TwoTracks();
  JointForecast f;
  f.dt_s = 0.1;
  f.origin_step = 3;
  f.mode_probabilities = {0.3, 0.7};
  AgentForecastTrack track;
  track.id = "a";
  track.modes.assign(2, std::vector<ForecastState>(2));
  track.modes[1][0].x = 7.0;
  track.modes[1][1].x = 8.0;
  track.modes[1][1].heading = 0.5;
  f.agents.push_back(track);
  const Scenario p = WithForecastFuture(scene, 3, f, 1);
  EXPECT_EQ(p.num_timesteps, 6);
  EXPECT_EQ(p.timestamps_ns.size(), 6u);
  ASSERT_EQ(p.tracks[0].states.size(), 6u);
  EXPECT_DOUBLE_EQ(p.tracks[0].states[3].x, 0.3);  // observed: kept
  EXPECT_DOUBLE_EQ(p.tracks[0].states[4].x, 7.0);
  EXPECT_DOUBLE_EQ(p.tracks[0].states[5].x, 8.0);
  EXPECT_DOUBLE_EQ(p.tracks[0].states[5].heading, 0.5);
  EXPECT_TRUE(p.tracks[1].states[3].valid);
  EXPECT_FALSE(p.tracks[1].states[4].valid);  // not forecast: no future
}

TEST(PredictScene, ForecastsTheSceneFutureConditionedOnTheFocalWithoutAnEgo) {
  const Scenario scene = TwoTracks();
  ConstantVelocityPredictor predictor;
  const ScenePrediction p = PredictScene(scene, predictor, "", {});
  EXPECT_EQ(p.current_step, 3);
  EXPECT_EQ(p.ego_id, "");
  EXPECT_EQ(p.forecast.NumSteps(), 6);  // the scene's 6 future steps
  EXPECT_EQ(p.best_mode, 0);
  EXPECT_NE(p.BriefReport().find("conditioned on the focal a"), std::string::npos);
  EXPECT_EQ(p.Title("two", "cv").substr(0, 29), "two  cv: K=1 joint futures, b");
}

}  // namespace
}  // namespace cogdrive::predict
