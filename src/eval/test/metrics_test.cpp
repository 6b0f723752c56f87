// Argoverse 2 and joint metrics on tiny hand-made cases (expected values worked out in the
// comments).
#include <gtest/gtest.h>

#include "cogdrive/eval/metrics.h"

namespace cogdrive::eval {
namespace {

// Ground truth along +x: (1,0), (2,0), (3,0).
FutureTruth Line3() { return {{{1, 0}, {2, 0}, {3, 0}}, {true, true, true}}; }

TEST(Metrics, AdeFdeAndMissAsAv2) {
  const FutureTruth gt = Line3();
  const std::vector<Trajectory> modes{
      {{1, 1}, {2, 1}, {3, 1}},  // 1 m off everywhere: ADE 1, FDE 1
      {{1, 0}, {2, 0}, {6, 4}},  // errors 0, 0, 5: ADE 5/3, FDE 5
      {{1, 0}, {2, 0}, {3, 2}},  // FDE exactly 2.0: not a miss (strictly greater)
  };
  const auto ade = ComputeAde(modes, gt);
  const auto fde = ComputeFde(modes, gt);
  const auto miss = ComputeIsMissedPrediction(modes, gt);
  EXPECT_DOUBLE_EQ(ade[0], 1.0);
  EXPECT_DOUBLE_EQ(ade[1], 5.0 / 3.0);
  EXPECT_DOUBLE_EQ(fde[0], 1.0);
  EXPECT_DOUBLE_EQ(fde[1], 5.0);
  EXPECT_FALSE(miss[0]);
  EXPECT_TRUE(miss[1]);
  EXPECT_FALSE(miss[2]);
}

TEST(Metrics, BrierFdeWithAndWithoutNormalisation) {
  const FutureTruth gt = Line3();
  const std::vector<Trajectory> modes{{{1, 1}, {2, 1}, {3, 1}}, {{1, 0}, {2, 0}, {6, 4}}};
  // Raw p = (0.6, 0.2): 1 + 0.4^2 = 1.16 and 5 + 0.8^2 = 5.64.
  const auto raw = ComputeBrierFde(modes, gt, {0.6, 0.2}, false);
  EXPECT_NEAR(raw[0], 1.16, 1e-12);
  EXPECT_NEAR(raw[1], 5.64, 1e-12);
  // Normalised p = (0.75, 0.25): 1 + 0.0625 and 5 + 0.5625.
  const auto norm = ComputeBrierFde(modes, gt, {0.6, 0.2}, true);
  EXPECT_NEAR(norm[0], 1.0625, 1e-12);
  EXPECT_NEAR(norm[1], 5.5625, 1e-12);
}

TEST(Metrics, TheEndpointBestModeDecidesMinAde) {
  const FutureTruth gt = Line3();
  const std::vector<Trajectory> modes{
      {{1, 0}, {2, 0}, {3, 1.5}},        // ADE 0.5 (the lowest), FDE 1.5
      {{1, 1.2}, {2, 1.2}, {3, 1.2}},    // ADE 1.2, FDE 1.2 (the lowest)
  };
  const AgentMetrics m = ScoreAgent(modes, {0.5, 0.5}, gt, 6);
  EXPECT_EQ(m.best_mode, 1);
  EXPECT_DOUBLE_EQ(m.min_fde, 1.2);
  EXPECT_DOUBLE_EQ(m.min_ade, 1.2);  // not 0.5
  EXPECT_NEAR(m.brier_min_fde, 1.2 + 0.25, 1e-12);
  EXPECT_FALSE(m.missed);
}

TEST(Metrics, KOneIsTheMostProbableMode) {
  const FutureTruth gt = Line3();
  const std::vector<Trajectory> modes{
      {{1, 0}, {2, 0}, {3, 0}},  // perfect but improbable
      {{1, 3}, {2, 3}, {3, 3}},  // most probable: ADE = FDE = 3, a miss
      {{1, 1}, {2, 1}, {3, 1}},
  };
  const AgentMetrics m1 = ScoreAgent(modes, {0.1, 0.7, 0.2}, gt, 1);
  EXPECT_EQ(m1.best_mode, 1);
  EXPECT_DOUBLE_EQ(m1.min_fde, 3.0);
  EXPECT_DOUBLE_EQ(m1.min_ade, 3.0);
  EXPECT_TRUE(m1.missed);
  EXPECT_DOUBLE_EQ(m1.brier_min_fde, 3.0);  // its probability renormalised to 1
  const AgentMetrics m6 = ScoreAgent(modes, {0.1, 0.7, 0.2}, gt, 6);
  EXPECT_EQ(m6.best_mode, 0);
  EXPECT_DOUBLE_EQ(m6.min_fde, 0.0);
  EXPECT_NEAR(m6.brier_min_fde, 0.81, 1e-12);  // (1 - 0.1)^2
}

TEST(Metrics, OnlyTheKMostProbableModesCount) {
  const FutureTruth gt = Line3();
  // Modes 0..6 have FDE 7..1 m; mode 7 is perfect but the least probable of 8: at K = 6 the
  // two least probable (6 and 7) are dropped, so the best kept is mode 5 with FDE 2.
  std::vector<Trajectory> modes;
  std::vector<double> p;
  for (int k = 0; k < 8; ++k) {
    const double off = k < 7 ? 7.0 - k : 0.0;
    modes.push_back({{1, off}, {2, off}, {3, off}});
    p.push_back(8.0 - k);
  }
  const AgentMetrics m = ScoreAgent(modes, p, gt, 6);
  EXPECT_EQ(m.best_mode, 5);
  EXPECT_DOUBLE_EQ(m.min_fde, 2.0);
  // Kept p = 8..3, sum 33: mode 5 has 3/33.
  EXPECT_NEAR(m.brier_min_fde, 2.0 + (1 - 3.0 / 33) * (1 - 3.0 / 33), 1e-12);
}

TEST(Metrics, ProbabilitiesAreNormalised) {
  const FutureTruth gt = Line3();
  const std::vector<Trajectory> modes{{{1, 1}, {2, 1}, {3, 1}}, {{1, 5}, {2, 5}, {3, 5}}};
  // (2, 6) scores like (0.25, 0.75): mode 0 is endpoint-best with p = 0.25.
  const AgentMetrics a = ScoreAgent(modes, {2.0, 6.0}, gt, 6);
  const AgentMetrics b = ScoreAgent(modes, {0.25, 0.75}, gt, 6);
  EXPECT_DOUBLE_EQ(a.brier_min_fde, 1.0 + 0.5625);
  EXPECT_DOUBLE_EQ(a.brier_min_fde, b.brier_min_fde);
  const auto uniform = NormalizeProbabilities({0.0, 0.0});
  EXPECT_DOUBLE_EQ(uniform[0], 0.5);
}

TEST(Metrics, InvalidGroundTruthStepsAreSkippedForAde) {
  FutureTruth gt = Line3();
  gt.valid[1] = false;
  // Errors 1, (10: skipped), 3: ADE = (1 + 3) / 2 = 2.
  const std::vector<Trajectory> modes{{{1, 1}, {2, 10}, {3, 3}}};
  EXPECT_DOUBLE_EQ(ComputeAde(modes, gt)[0], 2.0);
  EXPECT_DOUBLE_EQ(ComputeFde(modes, gt)[0], 3.0);
}

TEST(Metrics, JointModesShareOneIndex) {
  // Two agents, two joint modes, T = 2, ground truth (0,0) -> (1,0) for agent a and
  // (0,5) -> (1,5) for agent b.
  const FutureTruth ga{{{0, 0}, {1, 0}}, {true, true}};
  const FutureTruth gb{{{0, 5}, {1, 5}}, {true, true}};
  const std::vector<Trajectory> a{
      {{0, 1}, {1, 1}},  // mode 0: errors 1, 1 -> ADE 1, FDE 1 (a's best)
      {{0, 0}, {1, 3}},  // mode 1: errors 0, 3 -> ADE 1.5, FDE 3
  };
  const std::vector<Trajectory> b{
      {{0, 10}, {1, 10}},  // mode 0: ADE 5, FDE 5
      {{0, 7}, {1, 7}},    // mode 1: ADE 2, FDE 2 (b's best)
  };
  // Mean FDE: mode 0 (1 + 5) / 2 = 3, mode 1 (3 + 2) / 2 = 2.5 -> shared mode 1, although
  // agent a alone would pick mode 0 (per-agent bests would average (1 + 2) / 2 = 1.5).
  const JointMetrics j = ScoreJoint({a, b}, {ga, gb}, {0.6, 0.4}, 6);
  EXPECT_EQ(j.best_mode, 1);
  EXPECT_DOUBLE_EQ(j.min_joint_fde, 2.5);
  EXPECT_DOUBLE_EQ(j.min_joint_ade, (1.5 + 2.0) / 2);
  EXPECT_EQ(j.num_agents, 2);
  // K = 1: the most probable joint mode (0): FDE 3, ADE (1 + 5) / 2 = 3.
  const JointMetrics j1 = ScoreJoint({a, b}, {ga, gb}, {0.6, 0.4}, 1);
  EXPECT_EQ(j1.best_mode, 0);
  EXPECT_DOUBLE_EQ(j1.min_joint_fde, 3.0);
  EXPECT_DOUBLE_EQ(j1.min_joint_ade, 3.0);
}

}  // namespace
}  // namespace cogdrive::eval
