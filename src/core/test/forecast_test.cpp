// JointForecast::At (interpolation between steps, (t + 1) * dt convention) and IsValid.
#include <gtest/gtest.h>

#include <cmath>

#include "cogdrive/core/forecast.h"

namespace cogdrive {
namespace {

// One agent, one mode, steps at t = 0.1, 0.2, 0.3 s: x = 1, 2, 4; heading 3.0, -3.0, -3.0.
JointForecast ThreeSteps() {
  JointForecast f;
  f.dt_s = 0.1;
  f.mode_probabilities = {1.0};
  AgentForecastTrack a;
  a.id = "a";
  a.modes = {{ForecastState{1.0, 0.0, 3.0, 0.1, 0.0, 0.1},
              ForecastState{2.0, 0.0, -3.0, 0.3, 0.0, 0.3},
              ForecastState{4.0, 0.0, -3.0, 0.3, 0.0, 0.3}}};
  f.agents = {a};
  return f;
}

TEST(JointForecast, AtInterpolatesWithTheStepConvention) {
  const JointForecast f = ThreeSteps();
  EXPECT_DOUBLE_EQ(f.At(0, 0, 0.0).x, 1.0);   // before the first step: held
  EXPECT_DOUBLE_EQ(f.At(0, 0, 0.1).x, 1.0);   // step 0 is at 0.1 s
  EXPECT_NEAR(f.At(0, 0, 0.15).x, 1.5, 1e-12);
  EXPECT_NEAR(f.At(0, 0, 0.25).x, 3.0, 1e-12);
  EXPECT_NEAR(f.At(0, 0, 0.15).cov_xx, 0.2, 1e-12);
  EXPECT_DOUBLE_EQ(f.At(0, 0, 9.0).x, 4.0);   // after the last step: held
  // Heading across +-pi along the shorter arc: halfway between 3.0 and -3.0 is pi.
  EXPECT_NEAR(std::abs(f.At(0, 0, 0.15).heading), std::acos(-1.0), 1e-9);
}

TEST(JointForecast, IsValidNamesTheField) {
  JointForecast f = ThreeSteps();
  std::string why;
  EXPECT_TRUE(f.IsValid(&why)) << why;
  f.mode_probabilities = {0.7};
  EXPECT_FALSE(f.IsValid(&why));
  EXPECT_NE(why.find("mode_probabilities"), std::string::npos) << why;
  f = ThreeSteps();
  f.agents[0].modes[0].pop_back();
  f.agents.push_back(ThreeSteps().agents[0]);
  EXPECT_FALSE(f.IsValid(&why));
  EXPECT_NE(why.find("agents[1].modes"), std::string::npos) << why;
  f = ThreeSteps();
  f.agents[0].modes[0][1].cov_xy = 1.0;  // |cov_xy| > sqrt(cov_xx cov_yy)
  EXPECT_FALSE(f.IsValid(&why));
  EXPECT_NE(why.find("positive semidefinite"), std::string::npos) << why;
}

// An agent's modes below the threshold become copies of its most probable mode, which takes
// their probability; an agent without own probabilities is left as it was.
TEST(JointForecast, MergeUnlikelyAgentModesKeepsKAndMovesTheProbability) {
  JointForecast f;
  f.mode_probabilities = {0.5, 0.3, 0.2};
  for (const char* id : {"own", "joint"}) {
    AgentForecastTrack a;
    a.id = id;
    a.modes = {{ForecastState{0, 0, 0}}, {ForecastState{1, 0, 0}}, {ForecastState{2, 0, 0}}};
    f.agents.push_back(a);
  }
  f.agents[0].mode_probabilities = {0.06, 0.9, 0.04};
  MergeUnlikelyAgentModes(&f, 0.05);
  const auto& own = f.agents[0];
  ASSERT_EQ(own.mode_probabilities.size(), 3u);
  EXPECT_DOUBLE_EQ(own.mode_probabilities[0], 0.06);
  EXPECT_NEAR(own.mode_probabilities[1], 0.94, 1e-12);
  EXPECT_EQ(own.mode_probabilities[2], 0.0);
  EXPECT_EQ(own.modes[0][0].x, 0.0);  // 0.06 >= 0.05: kept
  EXPECT_EQ(own.modes[2][0].x, 1.0);  // now mode 1's future
  EXPECT_EQ(f.agents[1].modes[2][0].x, 2.0);
  std::string why;
  EXPECT_TRUE(f.IsValid(&why)) << why;
}

}  // namespace
}  // namespace cogdrive
