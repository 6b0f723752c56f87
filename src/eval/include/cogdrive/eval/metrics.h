// cogdrive/eval/metrics.h — displacement metrics of multimodal forecasts, exactly as the
// Argoverse 2 motion-forecasting API defines them (av2-api,
// av2/datasets/motion_forecasting/eval/metrics.py), plus joint (multi-agent) metrics with one
// shared mode index, as the INTERACTION multi-agent track and M2I score joint predictions.
//
// Frame and units: map frame, metres. A trajectory holds the T future positions of one mode
// (step t = t + 1 steps after the last observed step).
//
// Per mode k of one agent (av2-api):
//   ADE_k   = mean over future steps of |pred_k[t] - gt[t]|
//   FDE_k   = |pred_k[T-1] - gt[T-1]|
//   miss_k  = FDE_k > miss_threshold_m (2.0 m)                (strictly greater)
//   brierFDE_k = FDE_k + (1 - p_k)^2, p normalised by its sum when `normalize`
// Extension for ground truth with gaps (AV2 focal tracks have none): ADE averages the valid
// steps only; FDE needs a valid final step (callers exclude agents without one).
//
// Scores of one agent at K (the benchmark's minADE/minFDE/MR/brier-minFDE):
//   the K most probable modes are kept (ties: lower index first), their probabilities
//   normalised to sum 1 (uniform when they sum to 0); the endpoint-best mode k* = argmin FDE
//   (first on ties) decides everything: minFDE = FDE_k*, minADE = ADE_k* (not the min over
//   modes of ADE), missed = FDE_k* > 2 m, brier-minFDE = FDE_k* + (1 - p_k*)^2.
//   K = 1 is therefore the most probable mode, with brier-minFDE_1 = minFDE_1.
//
// Joint scores over M agents at K (joint mode k = mode k of every agent, probabilities = the
// joint ones, the K most probable kept): k* = argmin over k of mean_a FDE_a,k;
// minJointFDE = mean_a FDE_a,k*, minJointADE = mean_a ADE_a,k* (the same mode for both).
//
// Example:
//   AgentMetrics m = ScoreAgent(modes, probabilities, truth, /*k=*/6);
//   // m.min_fde, m.min_ade, m.missed, m.brier_min_fde, m.best_mode
#pragma once

#include <vector>

#include "cogdrive/core/geometry.h"

namespace cogdrive::eval {

using Trajectory = std::vector<Vec2>;  // [T] future positions of one mode, map frame

// Ground truth of one agent over the T future steps.
struct FutureTruth {
  std::vector<Vec2> positions;  // [T]
  std::vector<bool> valid;      // [T]
  int NumSteps() const { return static_cast<int>(positions.size()); }
  bool FinalValid() const { return !valid.empty() && valid.back(); }
};

constexpr double kMissThresholdM = 2.0;

// Per-mode values ([K]) as av2-api. Every mode must have gt.NumSteps() steps; FDE and the
// miss flags need gt.FinalValid(); ADE needs one valid step (checked: programmer errors).
std::vector<double> ComputeAde(const std::vector<Trajectory>& modes, const FutureTruth& gt);
std::vector<double> ComputeFde(const std::vector<Trajectory>& modes, const FutureTruth& gt);
std::vector<bool> ComputeIsMissedPrediction(const std::vector<Trajectory>& modes, const FutureTruth& gt,
                                            double miss_threshold_m = kMissThresholdM);
std::vector<double> ComputeBrierFde(const std::vector<Trajectory>& modes, const FutureTruth& gt,
                                    const std::vector<double>& probabilities, bool normalize);

// p / sum(p); uniform when the sum is not positive. Probabilities must be >= 0.
std::vector<double> NormalizeProbabilities(const std::vector<double>& probabilities);
// Indices of the min(k, size) largest probabilities, most probable first (ties: lower index).
std::vector<int> TopModes(const std::vector<double>& probabilities, int k);

struct AgentMetrics {
  double min_ade = 0.0;        // m, ADE of the endpoint-best mode
  double min_fde = 0.0;        // m
  double brier_min_fde = 0.0;  // m + (1 - p)^2
  bool missed = false;         // min_fde > miss threshold
  int best_mode = 0;           // index into the given modes
  // Probabilities among the K kept modes, normalised: of the endpoint-best mode (the p of
  // brier-minFDE) and of the most probable mode; whether the most probable is the best.
  double best_probability = 0.0, top_probability = 0.0;
  bool top_is_best = false;
};
// Scores of one agent at K (see the top of the file). modes and probabilities have the same
// size >= 1.
AgentMetrics ScoreAgent(const std::vector<Trajectory>& modes, const std::vector<double>& probabilities,
                        const FutureTruth& gt, int k, double miss_threshold_m = kMissThresholdM);

struct JointMetrics {
  double min_joint_ade = 0.0;  // m
  double min_joint_fde = 0.0;  // m
  int best_mode = 0;           // the shared mode index
  int num_agents = 0;
};
// agents_modes[a] = the modes of agent a (all with the same K as joint_probabilities);
// truths[a] its ground truth (final step valid).
JointMetrics ScoreJoint(const std::vector<std::vector<Trajectory>>& agents_modes,
                        const std::vector<FutureTruth>& truths,
                        const std::vector<double>& joint_probabilities, int k);

}  // namespace cogdrive::eval
