// cogdrive/eval/evaluate.h — scoring forecasts against the ground truth of scenes, one scene
// or a whole dataset, with breakdowns; the library behind `cogdrive eval`.
//
// What is scored (metric definitions: cogdrive/eval/metrics.h):
//   - single-agent (Argoverse 2 benchmark): the target tracks (options.targets, below), each
//     on its own; minADE, minFDE, MR (2 m), brier-minFDE at K = 1 and K = options.k (default
//     6), averaged over targets. A forecast with fewer than k modes is scored with the modes
//     it has. Targets:
//       focal  — the focal track only (the benchmark; the default);
//       scored — the focal and, on Argoverse 2 scenes (source "av2"), the tracks of category
//                SCORED; on other scenes (INTERACTION, generated) every track valid at every
//                step of the scene;
//       all    — the focal and every track valid at the last observed and the final step.
//     Every target needs a valid state at the last observed step and at the final step.
//   - calibration of the single-agent forecasts at K (over targets):
//       mean_p_best — mean probability (top K, normalised) of the endpoint-best mode;
//       ece — expected calibration error of the top mode: targets binned by the top mode's
//             probability into 10 bins of [0, 1]; ece = sum_b (n_b / N) |acc_b - conf_b|,
//             acc_b = share of the bin whose top mode is the endpoint-best one, conf_b = the
//             bin's mean top probability (Guo et al. 2017);
//       coverage — where the prediction carries covariances (a predictor does; files do
//             not): the share of true future points inside the 1-sigma / 2-sigma ellipse of
//             the endpoint-best mode, d^2 = e^T Sigma^-1 e <= 1 / <= 4 (a 2-D Gaussian puts
//             39.3 % / 86.5 % inside), per future step and over all steps; steps whose
//             covariance is not positive definite are not counted.
//   - joint (INTERACTION / M2I): the focal plus every scored track (category "scored") that
//     is valid at the last observed step and at the final future step, one shared mode index;
//     minJointADE / minJointFDE at K = 1 and K = k. Only scenes with at least one such scored
//     track besides the focal contribute; a scene whose prediction lacks one of them is left
//     out of the joint averages (counted in num_joint_incomplete).
//   - A scene is excluded (counted, with the reason) when it has no focal track, no future
//     steps, a focal not valid at the last observed step, or a focal whose final future step
//     is invalid; or when the prediction source has nothing for it.
//
// Breakdowns (each a full metric set):
//   - by layout: scenario.tags["layout"] when present, else the city, else the source;
//   - by interaction mode: the scene's labels (scenario.interaction_labels; for scenes without
//     labels, e.g. real data, computed from the ground truth with options.interaction when
//     options.label_unlabelled_scenes, by default with the nearest neighbour only). The
//     scene's mode is that of its first non-neutral label (labels are nearest neighbour
//     first; generated scenes label their designed interaction partners), else "neutral";
//     "unlabelled" when there are no labels at all;
//   - rare: "yield_or_aggressive" (scene mode yield or aggressive), "tagged" (any
//     scenario.tags["rare"] other than "" and "none") and one set per rare tag value.
//
// Example:
//   auto lf = predict::MakePredictor("lane-following");
//   PredictorSource source(*lf);
//   EvalReport report = EvaluateDataset("data/av2/val", {}, EvalOptions{}, source);
//   std::cout << ReportTable(report);
#pragma once

#include <array>
#include <iosfwd>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "cogdrive/core/interaction_mode.h"
#include "cogdrive/core/scenario.h"
#include "cogdrive/eval/metrics.h"
#include "cogdrive/eval/predictions.h"
#include "cogdrive/io/dataset.h"
#include "cogdrive/predict/predictor.h"

namespace cogdrive::eval {

// Which tracks are scored on their own (top of the file).
enum class EvalTargets { kFocal, kScored, kAll };
const char* ToString(EvalTargets targets);  // "focal", "scored", "all"
// std::nullopt for another name.
std::optional<EvalTargets> ParseEvalTargets(const std::string& name);

struct EvalOptions {
  int k = 6;                                // the multimodal K (the benchmark's 6)
  EvalTargets targets = EvalTargets::kFocal;  // the tracks scored on their own
  double miss_threshold_m = kMissThresholdM;  // MR threshold, m (benchmark: 2.0)
  // Label scenes that carry no interaction labels (real data) from their ground truth, so
  // the interaction-mode breakdown also covers them.
  bool label_unlabelled_scenes = true;
  // Across machines: score only the scenes whose index in the load order (every scene read,
  // scorable or not) is part mod parts; the parts' files (EvalPartJson) merge into the report
  // of one run over every scene (MergeEvalParts).
  int part = 0, parts = 1;
  // How those labels are computed: the focal with its one nearest neighbour (on real scenes
  // with dozens of agents, "any of the 3 nearest is non-neutral" would label nearly every scene).
  InteractionModeOptions interaction = [] {
    InteractionModeOptions o;
    o.num_neighbors = 1;
    return o;
  }();
  bool IsValid(std::string* why) const;
};

// Where the predictions of a scene come from.
class PredictionSource {
 public:
  virtual ~PredictionSource() = default;
  virtual std::string Name() const = 0;  // for messages and the report
  // The predictions for `scene` (its future steps), or std::nullopt when the source has none
  // (the scene is then excluded and counted). Throws Error on bad input.
  virtual std::optional<ScenePrediction> Predict(const Scenario& scene) = 0;
  // Why the scene's timing does not fit the source (predict::Predictor::TimingMismatch),
  // empty when it fits or the source cannot tell (a file).
  virtual std::string TimingMismatch(const Scenario& /*scene*/) const { return {}; }
};

// The tracks scored on their own under `targets` (the focal first; rules at the top).
std::vector<std::string> TargetTracks(const Scenario& scene, EvalTargets targets);
// The tracks a predictor is asked for: TargetTracks, then the scored tracks valid at the
// last observed step (for the joint metrics).
std::vector<std::string> TracksToScore(const Scenario& scene, EvalTargets targets = EvalTargets::kFocal);

// A Predictor asked for TracksToScore(scene, targets) from the last observed step over every
// future step. The predictor must outlive the source.
class PredictorSource : public PredictionSource {
 public:
  explicit PredictorSource(predict::Predictor& predictor, EvalTargets targets = EvalTargets::kFocal)
      : predictor_(predictor), targets_(targets) {}
  std::string Name() const override { return predictor_.Name(); }
  std::optional<ScenePrediction> Predict(const Scenario& scene) override;
  std::string TimingMismatch(const Scenario& scene) const override { return predictor_.TimingMismatch(scene); }

 private:
  predict::Predictor& predictor_;
  EvalTargets targets_;
};

// Predictions read from a file: an Argoverse 2 submission when the name ends in ".parquet"
// (submission.h), else the JSON format (predictions.h); a scene absent from the file has none.
class FileSource : public PredictionSource {
 public:
  explicit FileSource(std::string path);  // reads and validates (LoadPredictions); throws InputError
  FileSource(PredictionSet predictions, std::string path)
      : path_(std::move(path)), predictions_(std::move(predictions)) {}
  std::string Name() const override { return path_; }
  std::optional<ScenePrediction> Predict(const Scenario& scene) override;
  const PredictionSet& predictions() const { return predictions_; }

 private:
  std::string path_;
  PredictionSet predictions_;
};

// One target track of a scene.
struct TargetResult {
  std::string track_id;
  AgentMetrics k1, kk;       // at K = 1 and K = options.k (kk's probabilities: calibration)
  // d^2 = e^T Sigma^-1 e of the endpoint-best mode per future step; NaN where the truth is
  // invalid or there is no positive-definite covariance. Empty without covariances.
  std::vector<double> mahalanobis2;
};

struct SceneResult {
  std::string scenario_id;
  long long index = -1;                 // in the load order (EvaluateDataset)
  std::optional<std::string> excluded;  // the reason, when the scene is not scored
  AgentMetrics k1, kk;                  // focal, at K = 1 and K = options.k
  std::vector<TargetResult> targets;    // the focal first
  std::optional<JointMetrics> joint1, jointk;
  bool joint_incomplete = false;        // scored agents exist but some lack a prediction
  std::string layout;
  std::string interaction_mode;         // "yield", "neutral", "aggressive" or "unlabelled"
  std::string rare_tag;                 // scenario.tags["rare"] when rare, else ""
};

// The scene's layout key and interaction mode (breakdown rules above).
std::string LayoutOf(const Scenario& scene);
std::string InteractionModeOf(const Scenario& scene, const EvalOptions& options);

// Whether and why a scene cannot be scored (no focal, no future ...), std::nullopt if it can.
std::optional<std::string> ExclusionReason(const Scenario& scene);

// Scores one scene. Throws InputError(source_name, "scenario S, track A, FIELD", ...) when
// the prediction lacks the focal or a trajectory's length differs from the scene's future.
SceneResult EvaluateScene(const Scenario& scene, const ScenePrediction& prediction,
                          const EvalOptions& options, const std::string& source_name = "predictions");

// Sums of one metric set; means (over targets) are taken when reported.
struct MetricSums {
  static constexpr int kCalibrationBins = 10;
  int num_scenes = 0;
  int num_targets = 0;
  double ade_1 = 0, fde_1 = 0, brier_1 = 0, ade_k = 0, fde_k = 0, brier_k = 0;
  int missed_1 = 0, missed_k = 0;
  double p_best = 0;
  std::array<int, kCalibrationBins> bin_count{};
  std::array<double, kCalibrationBins> bin_confidence{}, bin_correct{};
  std::vector<int> coverage_count, coverage_1sigma, coverage_2sigma;  // per future step
  double Ece() const;  // 0 without targets
  int num_joint = 0;
  double joint_ade_1 = 0, joint_fde_1 = 0, joint_ade_k = 0, joint_fde_k = 0;
  void Add(const SceneResult& r);
};

struct EvalReport {
  std::string source;  // predictor name or predictions file
  int k = 6;
  EvalTargets targets = EvalTargets::kFocal;
  double dt_s = 0.1;   // the scenes' step (the first scored scene's), for the coverage horizons
  MetricSums overall;
  std::map<std::string, MetricSums> by_layout, by_interaction_mode, by_rare_tag;
  MetricSums yield_or_aggressive, tagged_rare;
  int num_joint_incomplete = 0;
  std::vector<std::pair<std::string, std::string>> excluded;  // (scenario id, reason)
  std::vector<long long> excluded_index;                      // their SceneResult::index
  std::vector<SceneResult> scenes;                             // every scored scene, in order
  io::LoadSummary load;                                        // sources, skipped sources
  int num_timing_mismatch = 0;        // scenes whose timing does not fit the source
  std::string timing_mismatch;        // the first such scene's message
  long long timing_mismatch_index = -1;  // and its load-order index
  double seconds = 0.0;

  void Add(const SceneResult& r);
  // Scenes not scored: excluded scenes + skipped (unreadable) sources.
  int NumSkipped() const { return static_cast<int>(excluded.size()) + load.num_skipped; }
};

// Every scene under `data_path` (any source io::ForEachScene reads), scored against `source`.
// Unreadable sources are skipped and counted (load.strict rethrows); errors of the
// prediction source propagate. `save`, when given, receives every scene's predictions.
// `progress`, when given, gets a line about once a second (scenes/s, ETA by sources).
EvalReport EvaluateDataset(const std::string& data_path, const io::LoadOptions& load,
                           const EvalOptions& options, PredictionSource& source,
                           PredictionSet* save = nullptr, std::ostream* progress = nullptr);

// The same over scenes already in memory (e.g. from Python), in the given order: each
// scene's index is its position; load.num_sources = load.num_scenes = scenes.size().
EvalReport EvaluateScenes(const std::vector<const Scenario*>& scenes, const EvalOptions& options,
                          PredictionSource& source, PredictionSet* save = nullptr);

// One JSON object: targets, minADE_1, minFDE_1, MR_1, brier_minFDE_1, minADE_<k>, minFDE_<k>,
// MR_<k>, brier_minFDE_<k>, ece_<k>, mean_p_best_<k>, coverage_1sigma, coverage_2sigma (with
// covariances), num_scenes, num_targets, num_skipped (+ num_excluded, num_skipped_sources),
// reliability_<k> (the bins: lo, hi, n, and confidence, accuracy where n > 0),
// coverage_by_step {dt_s, count, 1sigma, 2sigma} (per future step; 0 where count is 0),
// minJointADE_<1,k>, minJointFDE_<1,k>, num_joint_scenes (when a scene had scored agents),
// num_timing_mismatch (+ timing_mismatch, the first message, when > 0),
// by_layout, by_interaction_mode, rare {yield_or_aggressive, tagged, by_tag}, excluded.
std::string ReportJson(const EvalReport& report);
// scenario id -> focal track id of every scored scene (SubmissionOptions::focal_track_ids).
std::map<std::string, std::string> FocalTrackIds(const EvalReport& report);
// A readable table of the same.
std::string ReportTable(const EvalReport& report);
// One JSON object per scored scene and line (the report's scenes, in order): scenario_id,
// layout, interaction_mode, rare_tag, minADE_1, minFDE_1, MR_1, minADE_<k>, minFDE_<k>,
// MR_<k>, brier_minFDE_<k>, best_mode_<k> (index of the endpoint-best mode among the given
// ones), and minJointADE_<k> / minJointFDE_<k> where the scene has joint metrics. Their
// means over the lines are the report's overall numbers.
std::string SceneResultsJsonl(const EvalReport& report);

// A part's complete results (every scene's SceneResult with its load-order index, excluded
// ones included, doubles written to round-trip exactly, NaN as null) and the report's
// source, k, targets, dt_s, load summary and timing mismatches, as JSON.
std::string EvalPartJson(const EvalReport& report, const EvalOptions& options);
// The report of one run over every scene from the files of parts 0..M-1 (any order): the
// scenes re-added in load order, so every sum, mean and table equals the unsplit run's
// (seconds: the parts' times summed).
// Throws InputError naming the file (unreadable, not a part file, a part missing or twice,
// parts of different runs: source, k, targets or part count differ).
EvalReport MergeEvalParts(const std::vector<std::string>& part_files);

// The reliability diagram of the top mode (the ece bins: accuracy against confidence, bar
// widths by count) and the coverage per horizon as a PNG, written atomically. Throws Error
// on I/O failure.
void WriteCalibrationPlot(const std::string& png_path, const EvalReport& report);

}  // namespace cogdrive::eval
