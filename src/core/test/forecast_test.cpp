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

}  // namespace
}  // namespace cogdrive
