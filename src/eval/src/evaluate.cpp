#include "cogdrive/eval/evaluate.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iomanip>
#include <ostream>

#include "cogdrive/core/error.h"
#include "cogdrive/eval/submission.h"
#include "cogdrive/io/shard.h"

namespace cogdrive::eval {

namespace {

FutureTruth TruthOf(const Scenario& scene, const Track& track) {
  FutureTruth gt;
  for (int t = scene.num_observed; t < scene.num_timesteps; ++t) {
    const bool ok = t < static_cast<int>(track.states.size()) && track.states[t].valid;
    gt.positions.push_back(ok ? track.states[t].position() : Vec2{});
    gt.valid.push_back(ok);
  }
  return gt;
}

// Checks one track's prediction against the scene (finite, >= 0, T steps); throws InputError.
void CheckTrackPrediction(const TrackPrediction& p, const Scenario& scene, const std::string& track_id,
                          const std::string& source_name) {
  const std::string where = "scenario " + scene.id + ", track " + track_id;
  const size_t steps = static_cast<size_t>(scene.num_timesteps - scene.num_observed);
  if (p.probabilities.empty() || p.probabilities.size() != p.trajectories.size())
    throw InputError(source_name, where + ", probabilities",
                     std::to_string(p.probabilities.size()) + " probabilities for " +
                         std::to_string(p.trajectories.size()) + " trajectories (need the same K >= 1)");
  for (size_t k = 0; k < p.probabilities.size(); ++k)
    if (!(std::isfinite(p.probabilities[k]) && p.probabilities[k] >= 0))
      throw InputError(source_name, where + ", probabilities[" + std::to_string(k) + "]",
                       "expected a finite probability >= 0");
  for (size_t k = 0; k < p.trajectories.size(); ++k) {
    const std::string field = where + ", trajectories[" + std::to_string(k) + "]";
    if (p.trajectories[k].size() != steps)
      throw InputError(source_name, field,
                       std::to_string(p.trajectories[k].size()) + " steps but the scene has " +
                           std::to_string(steps) + " future steps");
    for (size_t t = 0; t < steps; ++t)
      if (!IsFinite(p.trajectories[k][t]))
        throw InputError(source_name, field + "[" + std::to_string(t) + "]", "expected finite x, y");
  }
}

// Squared Mahalanobis distance of error e under the covariance (xx, xy, yy); NaN when the
// covariance is not positive definite.
double Mahalanobis2(Vec2 e, const std::array<double, 3>& c) {
  const double det = c[0] * c[2] - c[1] * c[1];
  if (!(c[0] > 0 && c[2] > 0 && det > 1e-12 * c[0] * c[2])) return std::nan("");
  return (c[2] * e.x * e.x - 2.0 * c[1] * e.x * e.y + c[0] * e.y * e.y) / det;
}

TargetResult ScoreTarget(const TrackPrediction& p, const FutureTruth& truth, const std::string& id,
                         const EvalOptions& options) {
  TargetResult t;
  t.track_id = id;
  t.k1 = ScoreAgent(p.trajectories, p.probabilities, truth, 1, options.miss_threshold_m);
  t.kk = ScoreAgent(p.trajectories, p.probabilities, truth, options.k, options.miss_threshold_m);
  const int best = t.kk.best_mode;
  if (static_cast<size_t>(best) < p.covariances.size()) {
    const auto& cov = p.covariances[best];
    t.mahalanobis2.assign(truth.NumSteps(), std::nan(""));
    for (int s = 0; s < truth.NumSteps() && s < static_cast<int>(cov.size()); ++s)
      if (truth.valid[s]) t.mahalanobis2[s] = Mahalanobis2(truth.positions[s] - p.trajectories[best][s], cov[s]);
  }
  return t;
}

// A focal with a valid observed state and at least one future step to forecast.
bool Predictable(const Scenario& scene) {
  const Track* focal = scene.Focal();
  if (focal == nullptr || scene.num_observed < 1 || scene.num_timesteps <= scene.num_observed) return false;
  for (int t = 0; t < scene.num_observed; ++t)
    if (focal->ValidAt(t)) return true;
  return false;
}

}  // namespace

bool EvalOptions::IsValid(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (k < 1) return fail("k: must be >= 1");
  if (parts < 1 || part < 0 || part >= parts)
    return fail("part/parts: expected 0 <= part < parts, got part " + std::to_string(part) + " of " + std::to_string(parts));
  if (!(std::isfinite(miss_threshold_m) && miss_threshold_m > 0)) return fail("miss_threshold_m: must be > 0");
  std::string sub;
  if (!interaction.IsValid(&sub)) return fail("interaction." + sub);
  return true;
}

const char* ToString(EvalTargets targets) {
  switch (targets) {
    case EvalTargets::kFocal: return "focal";
    case EvalTargets::kScored: return "scored";
    case EvalTargets::kAll: return "all";
  }
  return "focal";
}

std::optional<EvalTargets> ParseEvalTargets(const std::string& name) {
  for (EvalTargets t : {EvalTargets::kFocal, EvalTargets::kScored, EvalTargets::kAll})
    if (name == ToString(t)) return t;
  return std::nullopt;
}

std::vector<std::string> TargetTracks(const Scenario& scene, EvalTargets targets) {
  std::vector<std::string> ids;
  if (scene.Focal()) ids.push_back(scene.focal_track_id);
  if (targets == EvalTargets::kFocal) return ids;
  const int last_observed = scene.num_observed - 1, final_step = scene.num_timesteps - 1;
  const bool av2 = scene.source == "av2";
  for (const Track& t : scene.tracks) {
    if (t.id == scene.focal_track_id || !t.ValidAt(last_observed) || !t.ValidAt(final_step)) continue;
    bool take = targets == EvalTargets::kAll;
    if (targets == EvalTargets::kScored) {
      if (av2) {
        take = t.category == TrackCategory::kScored;
      } else {
        take = true;
        for (int s = 0; s < scene.num_timesteps && take; ++s) take = t.ValidAt(s);
      }
    }
    if (take) ids.push_back(t.id);
  }
  return ids;
}

std::vector<std::string> TracksToScore(const Scenario& scene, EvalTargets targets) {
  std::vector<std::string> ids = TargetTracks(scene, targets);
  for (const Track& t : scene.tracks)
    if (t.category == TrackCategory::kScored && t.ValidAt(scene.num_observed - 1) &&
        std::find(ids.begin(), ids.end(), t.id) == ids.end())
      ids.push_back(t.id);
  return ids;
}

std::optional<ScenePrediction> PredictorSource::Predict(const Scenario& scene) {
  predict::PredictionRequest request;
  request.scenario = &scene;
  request.current_step = scene.num_observed - 1;
  request.track_ids = TracksToScore(scene, targets_);
  request.horizon_steps = scene.num_timesteps - scene.num_observed;
  return FromForecast(predictor_.Predict(request));
}

FileSource::FileSource(std::string path) : path_(std::move(path)), predictions_(LoadPredictions(path_)) {}

std::optional<ScenePrediction> FileSource::Predict(const Scenario& scene) {
  auto it = predictions_.find(scene.id);
  if (it == predictions_.end()) return std::nullopt;
  return it->second;
}

std::string LayoutOf(const Scenario& scene) {
  auto it = scene.tags.find("layout");
  if (it != scene.tags.end() && !it->second.empty()) return it->second;
  if (!scene.city.empty()) return scene.city;
  if (!scene.source.empty()) return scene.source;
  return "unknown";
}

std::string InteractionModeOf(const Scenario& scene, const EvalOptions& options) {
  std::vector<InteractionLabel> computed;
  const std::vector<InteractionLabel>* labels = &scene.interaction_labels;
  if (labels->empty() && options.label_unlabelled_scenes) {
    computed = ComputeInteractionLabels(scene, options.interaction);
    labels = &computed;
  }
  if (labels->empty()) return "unlabelled";
  for (const auto& l : *labels)
    if (l.mode != 0) return InteractionModeName(l.mode);
  return InteractionModeName(0);
}

std::optional<std::string> ExclusionReason(const Scenario& scene) {
  const Track* focal = scene.Focal();
  if (focal == nullptr) return "no focal track";
  if (scene.num_observed < 1 || scene.num_timesteps <= scene.num_observed) return "no future steps";
  bool observed = false;
  for (int t = 0; t < scene.num_observed && !observed; ++t) observed = focal->ValidAt(t);
  if (!observed) return "focal track " + focal->id + " has no valid observed state";
  if (!focal->ValidAt(scene.num_timesteps - 1))
    return "focal track " + focal->id + " has no valid final future step";
  return std::nullopt;
}

SceneResult EvaluateScene(const Scenario& scene, const ScenePrediction& prediction, const EvalOptions& options,
                          const std::string& source_name) {
  std::string why;
  if (!options.IsValid(&why)) throw ConfigError("eval options", why);
  SceneResult r;
  r.scenario_id = scene.id;
  r.layout = LayoutOf(scene);
  r.rare_tag = scene.RareBehaviour();
  r.excluded = ExclusionReason(scene);
  if (r.excluded) return r;
  r.interaction_mode = InteractionModeOf(scene, options);

  auto focal_it = prediction.find(scene.focal_track_id);
  if (focal_it == prediction.end())
    throw InputError(source_name, "scenario " + scene.id + ", track " + scene.focal_track_id,
                     "no prediction for the focal track");
  const TrackPrediction& focal = focal_it->second;
  CheckTrackPrediction(focal, scene, scene.focal_track_id, source_name);
  const FutureTruth focal_truth = TruthOf(scene, *scene.Focal());
  for (const std::string& id : TargetTracks(scene, options.targets)) {
    auto it = prediction.find(id);
    if (it == prediction.end())
      throw InputError(source_name, "scenario " + scene.id + ", track " + id,
                       std::string("no prediction for this target track (--targets ") + ToString(options.targets) +
                           " scores it)");
    CheckTrackPrediction(it->second, scene, id, source_name);
    r.targets.push_back(ScoreTarget(it->second, TruthOf(scene, *scene.FindTrack(id)), id, options));
  }
  r.k1 = r.targets.front().k1;
  r.kk = r.targets.front().kk;

  // Joint: the focal and the scored tracks valid at the last observed and final steps.
  std::vector<std::vector<Trajectory>> modes{focal.trajectories};
  std::vector<FutureTruth> truths{focal_truth};
  for (const Track& t : scene.tracks) {
    if (t.category != TrackCategory::kScored || t.id == scene.focal_track_id) continue;
    if (!t.ValidAt(scene.num_observed - 1) || !t.ValidAt(scene.num_timesteps - 1)) continue;
    auto it = prediction.find(t.id);
    if (it == prediction.end()) {
      r.joint_incomplete = true;
      continue;
    }
    CheckTrackPrediction(it->second, scene, t.id, source_name);
    if (it->second.trajectories.size() != focal.trajectories.size())
      throw InputError(source_name, "scenario " + scene.id + ", track " + t.id + ", trajectories",
                       std::to_string(it->second.trajectories.size()) + " modes but the focal has " +
                           std::to_string(focal.trajectories.size()) + " (joint modes need the same K)");
    modes.push_back(it->second.trajectories);
    truths.push_back(TruthOf(scene, t));
  }
  if (modes.size() >= 2 && !r.joint_incomplete) {
    r.joint1 = ScoreJoint(modes, truths, focal.probabilities, 1);
    r.jointk = ScoreJoint(modes, truths, focal.probabilities, options.k);
  }
  return r;
}

void MetricSums::Add(const SceneResult& r) {
  if (r.excluded) return;
  ++num_scenes;
  for (const TargetResult& t : r.targets) {
    ++num_targets;
    ade_1 += t.k1.min_ade;
    fde_1 += t.k1.min_fde;
    brier_1 += t.k1.brier_min_fde;
    missed_1 += t.k1.missed;
    ade_k += t.kk.min_ade;
    fde_k += t.kk.min_fde;
    brier_k += t.kk.brier_min_fde;
    missed_k += t.kk.missed;
    p_best += t.kk.best_probability;
    const int bin = std::clamp(static_cast<int>(t.kk.top_probability * kCalibrationBins), 0, kCalibrationBins - 1);
    ++bin_count[bin];
    bin_confidence[bin] += t.kk.top_probability;
    bin_correct[bin] += t.kk.top_is_best;
    const size_t T = t.mahalanobis2.size();
    if (coverage_count.size() < T) {
      coverage_count.resize(T, 0);
      coverage_1sigma.resize(T, 0);
      coverage_2sigma.resize(T, 0);
    }
    for (size_t s = 0; s < T; ++s) {
      const double d2 = t.mahalanobis2[s];
      if (!std::isfinite(d2)) continue;
      ++coverage_count[s];
      coverage_1sigma[s] += d2 <= 1.0;
      coverage_2sigma[s] += d2 <= 4.0;
    }
  }
  if (r.joint1 && r.jointk) {
    ++num_joint;
    joint_ade_1 += r.joint1->min_joint_ade;
    joint_fde_1 += r.joint1->min_joint_fde;
    joint_ade_k += r.jointk->min_joint_ade;
    joint_fde_k += r.jointk->min_joint_fde;
  }
}

double MetricSums::Ece() const {
  if (num_targets == 0) return 0.0;
  double ece = 0.0;
  for (int b = 0; b < kCalibrationBins; ++b)
    if (bin_count[b] > 0) ece += std::abs(bin_correct[b] - bin_confidence[b]) / num_targets;
  return ece;
}

void EvalReport::Add(const SceneResult& r) {
  if (r.excluded) {
    excluded.emplace_back(r.scenario_id, *r.excluded);
    excluded_index.push_back(r.index);
    return;
  }
  overall.Add(r);
  scenes.push_back(r);
  by_layout[r.layout].Add(r);
  by_interaction_mode[r.interaction_mode].Add(r);
  if (r.interaction_mode == "yield" || r.interaction_mode == "aggressive") yield_or_aggressive.Add(r);
  if (!r.rare_tag.empty()) {
    tagged_rare.Add(r);
    by_rare_tag[r.rare_tag].Add(r);
  }
  num_joint_incomplete += r.joint_incomplete;
}

namespace {

// What EvaluateDataset and EvaluateScenes do with each scene, in load order.
class SceneScorer {
 public:
  SceneScorer(const EvalOptions& options, PredictionSource& source, PredictionSet* save)
      : options_(options), source_(source), save_(save) {
    std::string why;
    if (!options.IsValid(&why)) throw ConfigError("eval options", why);
    report_.source = source.Name();
    report_.k = options.k;
    report_.targets = options.targets;
  }
  // Scores (or excludes) the scene with load-order index `index`, unless another part's.
  void Add(const Scenario& scene, long long index) {
    if (index % options_.parts != options_.part) return;  // another part's scene
    SceneResult r;
    r.scenario_id = scene.id;
    r.excluded = ExclusionReason(scene);
    // Predict whenever the focal can be predicted (saved even when not scorable).
    if (Predictable(scene)) {
      if (std::string why = source_.TimingMismatch(scene); !why.empty()) {
        if (report_.num_timing_mismatch++ == 0) report_.timing_mismatch = why, report_.timing_mismatch_index = index;
      }
      std::optional<ScenePrediction> prediction = source_.Predict(scene);
      if (!prediction) {
        r.excluded = "no prediction in " + source_.Name();
      } else {
        if (!r.excluded) {
          r = EvaluateScene(scene, *prediction, options_, source_.Name());
          if (!have_dt_) report_.dt_s = scene.dt_s, have_dt_ = true;
        }
        if (save_) (*save_)[scene.id] = std::move(*prediction);
      }
    }
    r.index = index;
    report_.Add(r);
  }
  EvalReport& report() { return report_; }

 private:
  const EvalOptions& options_;
  PredictionSource& source_;
  PredictionSet* save_;
  EvalReport report_;
  bool have_dt_ = false;
};

}  // namespace

EvalReport EvaluateDataset(const std::string& data_path, const io::LoadOptions& load, const EvalOptions& options,
                           PredictionSource& source, PredictionSet* save, std::ostream* progress) {
  SceneScorer scorer(options, source, save);
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(Clock::now() - start).count(); };
  const int total_sources = static_cast<int>(io::ListSceneSources(data_path).size());
  int sources_seen = 0, scenes_seen = 0;
  std::string last_source;
  double next_report_s = 1.0;

  EvalReport& report = scorer.report();
  report.load = io::ForEachScene(data_path, load, [&](const Scenario& scene) {
    const std::string source_file = io::SourceFileOf(scene.source_path);  // a shard is one source
    if (source_file != last_source) {
      ++sources_seen;
      last_source = source_file;
    }
    scorer.Add(scene, scenes_seen++);
    if (progress && elapsed() >= next_report_s) {
      const double t = elapsed();
      next_report_s = t + 1.0;
      const double eta = sources_seen > 0 ? t / sources_seen * (total_sources - sources_seen) : 0.0;
      *progress << "eval: " << scenes_seen << " scenes, " << std::fixed << std::setprecision(1)
                << scenes_seen / t << " scenes/s, source " << sources_seen << "/" << total_sources
                << ", ETA " << std::setprecision(0) << eta << " s\n"
                << std::defaultfloat << std::flush;
    }
    return true;
  });
  report.seconds = elapsed();
  if (progress && report.seconds >= 1.0)
    *progress << "eval: " << scenes_seen << " scenes in " << std::fixed << std::setprecision(1) << report.seconds
              << " s\n" << std::defaultfloat;
  return std::move(report);
}

EvalReport EvaluateScenes(const std::vector<const Scenario*>& scenes, const EvalOptions& options,
                          PredictionSource& source, PredictionSet* save) {
  SceneScorer scorer(options, source, save);
  const auto start = std::chrono::steady_clock::now();
  long long index = 0;
  for (const Scenario* scene : scenes) {
    if (!scene) throw ConfigError("scenes", "null scene at index " + std::to_string(index));
    scorer.Add(*scene, index++);
  }
  EvalReport& report = scorer.report();
  report.load.num_sources = report.load.num_scenes = static_cast<int>(scenes.size());
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return std::move(report);
}

std::map<std::string, std::string> FocalTrackIds(const EvalReport& report) {
  std::map<std::string, std::string> out;
  for (const SceneResult& scene : report.scenes)
    if (!scene.excluded && !scene.targets.empty()) out[scene.scenario_id] = scene.targets.front().track_id;
  return out;
}

}  // namespace cogdrive::eval
