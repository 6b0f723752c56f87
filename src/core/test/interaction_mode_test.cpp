#include <gtest/gtest.h>

#include <cmath>

#include "cogdrive/core/error.h"
#include "cogdrive/core/interaction_mode.h"

namespace cogdrive {
namespace {

// A straight constant-velocity track: position p0 + v * t * dt at steps 0..n-1.
Track Straight(const std::string& id, Vec2 p0, Vec2 v, int n, double dt = 0.1) {
  Track t;
  t.id = id;
  t.type = ObjectType::kVehicle;
  for (int k = 0; k < n; ++k) {
    AgentState s;
    s.valid = true;
    s.x = p0.x + v.x * k * dt;
    s.y = p0.y + v.y * k * dt;
    s.vx = v.x;
    s.vy = v.y;
    s.heading = std::atan2(v.y, v.x);
    t.states.push_back(s);
  }
  return t;
}

// Crossing at the origin, 1 s observed + 3 s future at 10 Hz:
//
//            j (from the left, driving -y)  when from_left
//            |
//   i -----> + ----->          i drives +x at 10 m/s from (-10, 0): at the origin at t = 1 s
//            |
//            j (from the right, driving +y) otherwise
//
// j reaches the origin at j_arrival_s (10 m/s, starting 10 * j_arrival_s away).
Scenario Crossing(double j_arrival_s, bool from_left) {
  Scenario s;
  s.id = "crossing";
  s.num_timesteps = 40;
  s.num_observed = 10;
  s.focal_track_id = "i";
  s.tracks.push_back(Straight("i", {-10, 0}, {10, 0}, 40));
  const double d = 10.0 * j_arrival_s;
  s.tracks.push_back(from_left ? Straight("j", {0, d}, {0, -10}, 40)
                               : Straight("j", {0, -d}, {0, 10}, 40));
  ValidateScenario(s);
  return s;
}

TEST(InteractionMode, FocalPassingFirstIsAggressiveFromEitherSide) {
  InteractionModeOptions opt;
  for (bool from_left : {false, true}) {
    // i at the origin at 1.0 s, j at 2.0 s: i passes in front, j falls behind.
    const auto labels = ComputeInteractionLabels(Crossing(2.0, from_left), opt);
    ASSERT_EQ(labels.size(), 1u);
    EXPECT_EQ(labels[0].neighbor_id, "j");
    EXPECT_EQ(labels[0].mode, 1) << "from_left=" << from_left;
    EXPECT_GT(labels[0].cumulative_bearing_change_rad, opt.threshold_rad);
  }
}

TEST(InteractionMode, FocalPassingSecondIsYieldFromEitherSide) {
  InteractionModeOptions opt;
  for (bool from_left : {false, true}) {
    // j at the origin at 1.5 s, i (starting farther back) at 2.5 s: j passes in front.
    Scenario s = Crossing(1.5, from_left);
    s.tracks[0] = Straight("i", {-25, 0}, {10, 0}, 40);  // i at the origin at 2.5 s
    const auto labels = ComputeInteractionLabels(s, opt);
    ASSERT_EQ(labels.size(), 1u);
    EXPECT_EQ(labels[0].mode, -1) << "from_left=" << from_left;
    EXPECT_LT(labels[0].cumulative_bearing_change_rad, -opt.threshold_rad);
  }
}

TEST(InteractionMode, HandComputedBearingChange) {
  // i static at the origin facing +x; j moves from (10, -10) to (10, 10) over the future:
  // world bearing from -45 deg to +45 deg, j on i's right (side -1): side * dtheta = -pi/2.
  Scenario s;
  s.num_timesteps = 3;
  s.num_observed = 1;
  s.focal_track_id = "i";
  s.tracks.push_back(Straight("i", {0, 0}, {0, 0}, 3));
  s.tracks.push_back(Straight("j", {10, -10}, {0, 100}, 3));  // (10,-10), (10,0), (10,10)
  const auto labels = ComputeInteractionLabels(s, {});
  ASSERT_EQ(labels.size(), 1u);
  EXPECT_NEAR(labels[0].cumulative_bearing_change_rad, -kPi / 2, 1e-12);
  EXPECT_EQ(labels[0].mode, -1);
}

TEST(InteractionMode, FollowingInLaneIsNeutral) {
  Scenario s;
  s.num_timesteps = 40;
  s.num_observed = 10;
  s.focal_track_id = "i";
  s.tracks.push_back(Straight("i", {0, 0}, {10, 0}, 40));
  s.tracks.push_back(Straight("lead", {15, 0.2}, {9, 0}, 40));
  s.tracks.push_back(Straight("beside", {1, 3.5}, {10.5, 0}, 40));
  const auto labels = ComputeInteractionLabels(s, {});
  ASSERT_EQ(labels.size(), 2u);
  EXPECT_EQ(labels[0].neighbor_id, "beside");  // nearest first
  for (const auto& l : labels) EXPECT_EQ(l.mode, 0) << l.neighbor_id;
}

TEST(InteractionMode, ThresholdAndNeighbourCountAreHonoured) {
  InteractionModeOptions opt;
  opt.threshold_rad = 10.0;  // nothing exceeds it
  EXPECT_EQ(ComputeInteractionLabels(Crossing(2.0, false), opt)[0].mode, 0);
  opt.num_neighbors = 0;
  EXPECT_TRUE(ComputeInteractionLabels(Crossing(2.0, false), opt).empty());
  opt.threshold_rad = -1.0;
  std::string why;
  EXPECT_FALSE(opt.IsValid(&why));
  EXPECT_NE(why.find("threshold_rad"), std::string::npos);
  EXPECT_THROW(ComputeInteractionLabels(Crossing(2.0, false), opt), ConfigError);
}

}  // namespace
}  // namespace cogdrive
