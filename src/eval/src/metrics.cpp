#include "cogdrive/eval/metrics.h"

#include <algorithm>
#include <numeric>

#include "cogdrive/core/error.h"

namespace cogdrive::eval {

namespace {
void CheckShapes(const std::vector<Trajectory>& modes, const FutureTruth& gt) {
  COGDRIVE_CHECK(gt.valid.size() == gt.positions.size(), "ground truth: positions/valid sizes differ");
  for (const auto& m : modes)
    COGDRIVE_CHECK(m.size() == gt.positions.size(), "mode length differs from the ground truth");
}
}  // namespace

std::vector<double> ComputeAde(const std::vector<Trajectory>& modes, const FutureTruth& gt) {
  CheckShapes(modes, gt);
  const int n_valid = static_cast<int>(std::count(gt.valid.begin(), gt.valid.end(), true));
  COGDRIVE_CHECK(n_valid > 0, "ADE needs a valid ground-truth step");
  std::vector<double> ade;
  ade.reserve(modes.size());
  for (const auto& m : modes) {
    double sum = 0.0;
    for (int t = 0; t < gt.NumSteps(); ++t)
      if (gt.valid[t]) sum += Distance(m[t], gt.positions[t]);
    ade.push_back(sum / n_valid);
  }
  return ade;
}

std::vector<double> ComputeFde(const std::vector<Trajectory>& modes, const FutureTruth& gt) {
  CheckShapes(modes, gt);
  COGDRIVE_CHECK(gt.FinalValid(), "FDE needs a valid final ground-truth step");
  std::vector<double> fde;
  fde.reserve(modes.size());
  for (const auto& m : modes) fde.push_back(Distance(m.back(), gt.positions.back()));
  return fde;
}

std::vector<bool> ComputeIsMissedPrediction(const std::vector<Trajectory>& modes, const FutureTruth& gt,
                                            double miss_threshold_m) {
  std::vector<bool> missed;
  for (double f : ComputeFde(modes, gt)) missed.push_back(f > miss_threshold_m);
  return missed;
}

std::vector<double> NormalizeProbabilities(const std::vector<double>& p) {
  double sum = 0.0;
  for (double v : p) {
    COGDRIVE_CHECK(v >= 0, "probabilities must be >= 0");
    sum += v;
  }
  std::vector<double> out(p.size(), p.empty() ? 0.0 : 1.0 / p.size());
  if (sum > 0)
    for (size_t i = 0; i < p.size(); ++i) out[i] = p[i] / sum;
  return out;
}

std::vector<double> ComputeBrierFde(const std::vector<Trajectory>& modes, const FutureTruth& gt,
                                    const std::vector<double>& probabilities, bool normalize) {
  COGDRIVE_CHECK(modes.size() == probabilities.size(), "one probability per mode");
  const std::vector<double> p = normalize ? NormalizeProbabilities(probabilities) : probabilities;
  std::vector<double> out = ComputeFde(modes, gt);
  for (size_t k = 0; k < out.size(); ++k) out[k] += (1.0 - p[k]) * (1.0 - p[k]);
  return out;
}

std::vector<int> TopModes(const std::vector<double>& probabilities, int k) {
  std::vector<int> idx(probabilities.size());
  std::iota(idx.begin(), idx.end(), 0);
  std::stable_sort(idx.begin(), idx.end(),
                   [&](int a, int b) { return probabilities[a] > probabilities[b]; });
  if (static_cast<int>(idx.size()) > k) idx.resize(std::max(k, 0));
  return idx;
}

AgentMetrics ScoreAgent(const std::vector<Trajectory>& modes, const std::vector<double>& probabilities,
                        const FutureTruth& gt, int k, double miss_threshold_m) {
  COGDRIVE_CHECK(!modes.empty() && modes.size() == probabilities.size(), "one probability per mode, >= 1 mode");
  COGDRIVE_CHECK(k >= 1, "k must be >= 1");
  const std::vector<int> top = TopModes(probabilities, k);
  std::vector<Trajectory> kept;
  std::vector<double> kept_p;
  for (int i : top) {
    kept.push_back(modes[i]);
    kept_p.push_back(probabilities[i]);
  }
  const std::vector<double> fde = ComputeFde(kept, gt);
  const std::vector<double> ade = ComputeAde(kept, gt);
  const std::vector<double> brier = ComputeBrierFde(kept, gt, kept_p, /*normalize=*/true);
  const std::vector<double> p = NormalizeProbabilities(kept_p);
  const int best = static_cast<int>(std::min_element(fde.begin(), fde.end()) - fde.begin());
  AgentMetrics m;
  m.min_fde = fde[best];
  m.min_ade = ade[best];
  m.brier_min_fde = brier[best];
  m.missed = fde[best] > miss_threshold_m;
  m.best_mode = top[best];
  m.best_probability = p[best];
  m.top_probability = p.front();  // TopModes puts the most probable first
  m.top_is_best = best == 0;
  return m;
}

JointMetrics ScoreJoint(const std::vector<std::vector<Trajectory>>& agents_modes,
                        const std::vector<FutureTruth>& truths,
                        const std::vector<double>& joint_probabilities, int k) {
  COGDRIVE_CHECK(!agents_modes.empty() && agents_modes.size() == truths.size(), "one truth per agent");
  const std::vector<int> top = TopModes(joint_probabilities, k);
  std::vector<double> mean_fde(top.size(), 0.0), mean_ade(top.size(), 0.0);
  const double m = static_cast<double>(agents_modes.size());
  for (size_t a = 0; a < agents_modes.size(); ++a) {
    COGDRIVE_CHECK(agents_modes[a].size() == joint_probabilities.size(), "every agent needs K modes");
    std::vector<Trajectory> kept;
    for (int i : top) kept.push_back(agents_modes[a][i]);
    const auto fde = ComputeFde(kept, truths[a]);
    const auto ade = ComputeAde(kept, truths[a]);
    for (size_t j = 0; j < top.size(); ++j) {
      mean_fde[j] += fde[j] / m;
      mean_ade[j] += ade[j] / m;
    }
  }
  const int best = static_cast<int>(std::min_element(mean_fde.begin(), mean_fde.end()) - mean_fde.begin());
  JointMetrics j;
  j.min_joint_fde = mean_fde[best];
  j.min_joint_ade = mean_ade[best];
  j.best_mode = top[best];
  j.num_agents = static_cast<int>(agents_modes.size());
  return j;
}

}  // namespace cogdrive::eval
