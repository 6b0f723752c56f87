// Scene and dataset evaluation: exclusions, joint agents, breakdowns, bad predictions, and
// the two baselines on the four real Argoverse 2 scenarios.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <sys/wait.h>

#include <nlohmann/json.hpp>

#include "cogdrive/core/error.h"
#include "cogdrive/eval/evaluate.h"
#include "cogdrive/predict/baselines.h"
#include "test_cli.h"
#include "test_data.h"

namespace cogdrive::eval {
namespace {

// 5 steps, 3 observed (future steps 3, 4): focal "f" on y = 0 and scored "s" on y = 10,
// both at x = step; an unscored "u".
Scenario TinyScene() {
  Scenario s;
  s.id = "tiny";
  s.source = "generated";
  s.num_timesteps = 5;
  s.num_observed = 3;
  s.focal_track_id = "f";
  for (const char* id : {"f", "s", "u"}) {
    Track t;
    t.id = id;
    t.category = id[0] == 'f' ? TrackCategory::kFocal : id[0] == 's' ? TrackCategory::kScored
                                                                     : TrackCategory::kUnscored;
    const double y = id[0] == 'f' ? 0.0 : id[0] == 's' ? 10.0 : -10.0;
    for (int k = 0; k < 5; ++k) t.states.push_back({true, double(k), y, 0.0, 1.0, 0.0});
    s.tracks.push_back(t);
  }
  s.tags["layout"] = "roundabout";
  s.tags["rare"] = "late_yield";
  s.interaction_labels = {{"s", 0, 0.0}, {"u", -1, -0.5}};
  return s;
}

// Ground-truth future (3, y), (4, y) offset by dy in mode order.
TrackPrediction Offsets(double y, std::vector<double> dy, std::vector<double> p) {
  TrackPrediction tp;
  tp.probabilities = std::move(p);
  for (double d : dy) tp.trajectories.push_back({{3, y + d}, {4, y + d}});
  return tp;
}

TEST(EvaluateScene, ScoresTheFocalAndTheJointModes) {
  const Scenario s = TinyScene();
  ScenePrediction pred;
  // Focal: mode 0 is 1 m off, mode 1 is 3 m off. Scored: mode 0 5 m off, mode 1 2 m off.
  pred["f"] = Offsets(0, {1, 3}, {0.75, 0.25});
  pred["s"] = Offsets(10, {5, 2}, {0.75, 0.25});
  const SceneResult r = EvaluateScene(s, pred, EvalOptions{});
  ASSERT_FALSE(r.excluded);
  EXPECT_DOUBLE_EQ(r.k1.min_fde, 1.0);
  EXPECT_DOUBLE_EQ(r.kk.min_fde, 1.0);
  EXPECT_NEAR(r.kk.brier_min_fde, 1.0 + 0.0625, 1e-12);
  ASSERT_TRUE(r.jointk);
  EXPECT_EQ(r.jointk->best_mode, 1);               // (3 + 2) / 2 < (1 + 5) / 2
  EXPECT_DOUBLE_EQ(r.jointk->min_joint_fde, 2.5);
  EXPECT_DOUBLE_EQ(r.joint1->min_joint_fde, 3.0);  // mode 0, the most probable
  EXPECT_EQ(r.layout, "roundabout");
  EXPECT_EQ(r.interaction_mode, "yield");          // the first non-neutral label
  EXPECT_EQ(r.rare_tag, "late_yield");
}

// Targets. TinyScene is a generated scene: "scored" = every track valid at every step (all
// three here); once "u" has a gap in its history, only "f" and "s". On an AV2 scene "scored"
// follows the categories (f, s); "all" takes every track valid at the last observed and the
// final step.
TEST(EvaluateScene, TargetsFollowTheRulesOfEachSource) {
  Scenario s = TinyScene();
  using V = std::vector<std::string>;
  EXPECT_EQ(TargetTracks(s, EvalTargets::kFocal), (V{"f"}));
  EXPECT_EQ(TargetTracks(s, EvalTargets::kScored), (V{"f", "s", "u"}));
  s.tracks[2].states[0].valid = false;
  EXPECT_EQ(TargetTracks(s, EvalTargets::kScored), (V{"f", "s"}));
  EXPECT_EQ(TargetTracks(s, EvalTargets::kAll), (V{"f", "s", "u"}));
  s.source = "av2";
  s.tracks[2].states[0].valid = true;
  EXPECT_EQ(TargetTracks(s, EvalTargets::kScored), (V{"f", "s"}));
  s.tracks[1].states[4].valid = false;  // no final step: not a target
  EXPECT_EQ(TargetTracks(s, EvalTargets::kAll), (V{"f", "u"}));
  EXPECT_EQ(ParseEvalTargets("scored"), EvalTargets::kScored);
  EXPECT_FALSE(ParseEvalTargets("every"));
}

// Means over targets, and a target without a prediction is an error naming it.
TEST(EvaluateScene, ScoredTargetsAreAveragedOverTracks) {
  const Scenario s = TinyScene();
  ScenePrediction pred;
  pred["f"] = Offsets(0, {1, 3}, {0.75, 0.25});
  pred["s"] = Offsets(10, {5, 2}, {0.75, 0.25});
  pred["u"] = Offsets(-10, {0, 4}, {0.75, 0.25});
  EvalOptions o;
  o.targets = EvalTargets::kScored;
  EvalReport report;
  report.Add(EvaluateScene(s, pred, o));
  EXPECT_EQ(report.overall.num_scenes, 1);
  EXPECT_EQ(report.overall.num_targets, 3);
  EXPECT_NEAR(report.overall.fde_k / report.overall.num_targets, (1.0 + 2.0 + 0.0) / 3, 1e-12);
  pred.erase("u");
  try {
    EvaluateScene(s, pred, o, "preds.json");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("track u"), std::string::npos) << e.what();
  }
}

// Calibration by hand over four focal targets (K = 2): top probabilities 0.75, 0.75, 0.95,
// 0.55, the top mode best in the first, third and fourth. Bins: [0.7, 0.8) holds two with
// confidence 0.75 and accuracy 0.5 (gap 0.25), [0.9, 1) one (0.95 vs 1: gap 0.05), [0.5, 0.6)
// one (0.55 vs 1: gap 0.45): ece = (2 * 0.25 + 0.05 + 0.45) / 4 = 0.25. p of the best mode:
// 0.75, 0.25, 0.95, 0.55: mean 0.625.
// Coverage with the identity covariance (1 m^2 per axis): errors 1 m at both future steps
// (d^2 = 1: inside 1 sigma, boundary included) in the first scene, 3 m in the second (d^2 = 9:
// outside both), 1.5 m in the third (d^2 = 2.25: only 2 sigma), none in the fourth.
TEST(EvaluateScene, CalibrationAndCoverageByHand) {
  const Scenario s = TinyScene();
  auto with_cov = [](TrackPrediction tp) {
    for (size_t k = 0; k < tp.trajectories.size(); ++k) tp.covariances.push_back({{1, 0, 1}, {1, 0, 1}});
    return tp;
  };
  EvalReport report;
  for (auto [dy, p] : std::vector<std::pair<std::vector<double>, std::vector<double>>>{
           {{1, 3}, {0.75, 0.25}}, {{5, 3}, {0.75, 0.25}}, {{1.5, 4}, {0.95, 0.05}}, {{0, 4}, {0.55, 0.45}}}) {
    ScenePrediction pred;
    pred["f"] = with_cov(Offsets(0, dy, p));
    pred["s"] = Offsets(10, {0, 0}, p);
    report.Add(EvaluateScene(s, pred, EvalOptions{}));
  }
  const MetricSums& m = report.overall;
  EXPECT_NEAR(m.Ece(), 0.25, 1e-12);
  EXPECT_NEAR(m.p_best / m.num_targets, 0.625, 1e-12);
  ASSERT_EQ(m.coverage_count.size(), 2u);
  EXPECT_EQ(m.coverage_count[1], 4);
  EXPECT_EQ(m.coverage_1sigma[1], 2);  // d^2 = 1 and 0
  EXPECT_EQ(m.coverage_2sigma[1], 3);  // + d^2 = 2.25
  const auto j = nlohmann::json::parse(ReportJson(report));
  EXPECT_NEAR(j["ece_6"].get<double>(), 0.25, 1e-12);
  EXPECT_NEAR(j["mean_p_best_6"].get<double>(), 0.625, 1e-12);
  EXPECT_NEAR(j["coverage_1sigma"].get<double>(), 0.5, 1e-12);
  EXPECT_NEAR(j["coverage_2sigma"].get<double>(), 0.75, 1e-12);
  EXPECT_EQ(j["reliability_6"][7]["n"].get<int>(), 2);
  EXPECT_NEAR(j["reliability_6"][7]["accuracy"].get<double>(), 0.5, 1e-12);
  const std::string png = testing::TempDir("calibration_plot") + "/calibration.png";
  WriteCalibrationPlot(png, report);
  std::ifstream in(png, std::ios::binary);
  char magic[4] = {};
  in.read(magic, 4);
  EXPECT_EQ(std::string(magic + 1, 3), "PNG");
}

TEST(EvaluateScene, MissingScoredAgentLeavesTheJointOut) {
  const Scenario s = TinyScene();
  ScenePrediction pred;
  pred["f"] = Offsets(0, {1}, {1.0});
  const SceneResult r = EvaluateScene(s, pred, EvalOptions{});
  EXPECT_FALSE(r.jointk);
  EXPECT_TRUE(r.joint_incomplete);
}

TEST(EvaluateScene, ExcludesAFocalWithoutAValidFinalStep) {
  Scenario s = TinyScene();
  s.tracks[0].states[4].valid = false;
  const SceneResult r = EvaluateScene(s, {}, EvalOptions{});
  ASSERT_TRUE(r.excluded);
  EXPECT_NE(r.excluded->find("final future step"), std::string::npos) << *r.excluded;
  EvalReport report;
  report.Add(r);
  EXPECT_EQ(report.NumSkipped(), 1);
  EXPECT_EQ(report.overall.num_scenes, 0);
}

TEST(EvaluateScene, BadPredictionsNameTheSourceScenarioTrackAndField) {
  const Scenario s = TinyScene();
  auto message = [&](const ScenePrediction& p) -> std::string {
    try {
      EvaluateScene(s, p, EvalOptions{}, "preds.json");
    } catch (const InputError& e) {
      return e.what();
    }
    return "(no error)";
  };
  ScenePrediction no_focal;
  no_focal["s"] = Offsets(10, {0}, {1.0});
  EXPECT_EQ(message(no_focal), "preds.json: scenario tiny, track f: no prediction for the focal track");
  ScenePrediction short_traj;
  short_traj["f"] = {{1.0}, {{{3, 0}}}};
  EXPECT_EQ(message(short_traj),
            "preds.json: scenario tiny, track f, trajectories[0]: 1 steps but the scene has 2 future steps");
  ScenePrediction nan_point;
  nan_point["f"] = {{1.0}, {{{3, 0}, {std::nan(""), 0}}}};
  EXPECT_EQ(message(nan_point), "preds.json: scenario tiny, track f, trajectories[0][1]: expected finite x, y");
  ScenePrediction k_mismatch;
  k_mismatch["f"] = Offsets(0, {1, 3}, {0.5, 0.5});
  k_mismatch["s"] = Offsets(10, {1}, {1.0});
  EXPECT_NE(message(k_mismatch).find("track s, trajectories: 1 modes but the focal has 2"), std::string::npos)
      << message(k_mismatch);
}

// --- The four real Argoverse 2 scenarios -------------------------------------------------

EvalReport RunAv2(predict::Predictor& predictor, PredictionSet* save = nullptr) {
  PredictorSource source(predictor);
  return EvaluateDataset(testing::SharedData() + "/av2", io::LoadOptions{}, EvalOptions{}, source, save);
}

void ExpectFiniteNumbers(const nlohmann::json& j, const std::string& where) {
  if (j.is_number()) {
    EXPECT_TRUE(std::isfinite(j.get<double>())) << where;
  } else if (j.is_null()) {
    ADD_FAILURE() << "null (NaN?) at " << where;
  } else if (j.is_object() || j.is_array()) {
    for (const auto& [k, v] : j.items()) ExpectFiniteNumbers(v, where + "/" + k);
  }
}

TEST(EvaluateAv2, ConstantVelocityGivesFiniteMetrics) {
  predict::ConstantVelocityPredictor cv;
  const EvalReport r = RunAv2(cv);
  EXPECT_EQ(r.overall.num_scenes, 4);
  EXPECT_EQ(r.NumSkipped(), 0);
  const auto j = nlohmann::json::parse(ReportJson(r));
  ExpectFiniteNumbers(j, "");
  for (const char* key : {"minADE_1", "minFDE_1", "MR_1", "minADE_6", "minFDE_6", "MR_6", "brier_minFDE_6",
                          "num_scenes", "num_skipped", "by_layout", "by_interaction_mode", "rare"})
    EXPECT_TRUE(j.contains(key)) << key;
  const double fde1 = j["minFDE_1"].get<double>();
  EXPECT_GT(fde1, 0.0);
  // One mode: K = 6 scores the same mode, and brier-minFDE adds (1 - 1)^2 = 0.
  EXPECT_DOUBLE_EQ(j["minFDE_6"].get<double>(), fde1);
  EXPECT_DOUBLE_EQ(j["brier_minFDE_6"].get<double>(), fde1);
  int layout_scenes = 0;
  for (const auto& [name, m] : j["by_layout"].items()) layout_scenes += m["num_scenes"].get<int>();
  EXPECT_EQ(layout_scenes, 4);  // the cities partition the scenes
}

TEST(EvaluateAv2, LaneFollowingMultimodalIsNoWorseThanItsTopMode) {
  predict::LaneFollowingPredictor lf;
  PredictionSet saved;
  const EvalReport r = RunAv2(lf, &saved);
  ASSERT_EQ(r.overall.num_scenes, 4);
  const auto j = nlohmann::json::parse(ReportJson(r));
  ExpectFiniteNumbers(j, "");
  EXPECT_LE(j["minFDE_6"].get<double>(), j["minFDE_1"].get<double>());
  EXPECT_LE(j["MR_6"].get<double>(), j["MR_1"].get<double>());
  EXPECT_GT(j["minFDE_6"].get<double>(), 0.0);
  // Per-scene lines: one per scored scene, their means are the report's numbers.
  std::istringstream lines(SceneResultsJsonl(r));
  std::string line;
  int n = 0, missed = 0;
  double fde = 0.0, ade1 = 0.0;
  while (std::getline(lines, line)) {
    const auto s = nlohmann::json::parse(line);
    ++n;
    fde += s["minFDE_6"].get<double>();
    ade1 += s["minADE_1"].get<double>();
    missed += s["MR_6"].get<int>();
    EXPECT_FALSE(s["scenario_id"].get<std::string>().empty());
    EXPECT_GE(s["best_mode_6"].get<int>(), 0);
    EXPECT_LT(s["best_mode_6"].get<int>(), 6);
  }
  EXPECT_EQ(n, 4);
  EXPECT_NEAR(fde / n, j["minFDE_6"].get<double>(), 1e-9);
  EXPECT_NEAR(ade1 / n, j["minADE_1"].get<double>(), 1e-9);
  EXPECT_NEAR(static_cast<double>(missed) / n, j["MR_6"].get<double>(), 1e-12);
  // Saved predictions score identically when read back from a file.
  const std::string path = testing::TempDir("eval_saved") + "/lf.json";
  WritePredictions(path, saved);
  FileSource file(path);
  const EvalReport again =
      EvaluateDataset(testing::SharedData() + "/av2", io::LoadOptions{}, EvalOptions{}, file);
  const auto j2 = nlohmann::json::parse(ReportJson(again));
  for (const char* key : {"minADE_1", "minFDE_1", "MR_6", "minADE_6", "minFDE_6", "brier_minFDE_6"})
    EXPECT_DOUBLE_EQ(j2[key].get<double>(), j[key].get<double>()) << key;
  ASSERT_EQ(j.contains("minJointFDE_6"), j2.contains("minJointFDE_6"));
  if (j.contains("minJointFDE_6")) {
    EXPECT_DOUBLE_EQ(j2["minJointFDE_6"].get<double>(), j["minJointFDE_6"].get<double>());
  }
}

TEST(EvaluateAv2, ScenesMissingFromAPredictionsFileAreCounted) {
  FileSource empty(PredictionSet{}, "empty.json");
  const EvalReport r = EvaluateDataset(testing::SharedData() + "/av2", io::LoadOptions{}, EvalOptions{}, empty);
  EXPECT_EQ(r.overall.num_scenes, 0);
  EXPECT_EQ(r.NumSkipped(), 4);
}

// --- The command line (only in the project's test binary, which knows the CLI) -------------

using testing::RunCli;

TEST(EvalCli, JsonOnRealScenes) {
  if (std::string(COGDRIVE_CLI).empty()) GTEST_SKIP() << "module test binary: no CLI";
  std::string text;
  const std::string per_scene = testing::TempDir("eval_cli") + "/scenes.jsonl";
  ASSERT_EQ(RunCli("eval --data " + testing::SharedData() + "/av2 --predictor constant-velocity --json --no-progress"
                   " --per-scene " + per_scene,
                   &text), 0) << text;
  ASSERT_NE(text.find('{'), std::string::npos) << text;
  text = text.substr(text.find('{'));  // after the "wrote FILE" line on stderr
  std::ifstream scenes(per_scene);
  int lines = 0;
  for (std::string line; std::getline(scenes, line);) ++lines;
  EXPECT_EQ(lines, 4);
  const auto j = nlohmann::json::parse(text);
  EXPECT_EQ(j["num_scenes"].get<int>(), 4);
  EXPECT_GT(j["minFDE_1"].get<double>(), 0.0);
  EXPECT_EQ(j["num_skipped"].get<int>(), 0);
}

// --targets scored on the real AV2 scenes: the SCORED tracks join the focal ones, the
// calibration keys and the picture are there.
TEST(EvalCli, ScoredTargetsCalibrationAndPlot) {
  if (std::string(COGDRIVE_CLI).empty()) GTEST_SKIP() << "module test binary: no CLI";
  const std::string dir = testing::TempDir("eval_cli_scored");
  std::string text;
  ASSERT_EQ(RunCli("eval --data " + testing::SharedData() + "/av2 --predictor lane-following --json --no-progress"
                   " --targets scored --plot " + dir,
                   &text), 0) << text;
  text = text.substr(text.find('{'));
  const auto j = nlohmann::json::parse(text);
  EXPECT_EQ(j["targets"].get<std::string>(), "scored");
  EXPECT_EQ(j["num_scenes"].get<int>(), 4);
  EXPECT_GT(j["num_targets"].get<int>(), 4);
  for (const char* key : {"ece_6", "mean_p_best_6", "coverage_1sigma", "coverage_2sigma"}) {
    ASSERT_TRUE(j.contains(key)) << key;
    EXPECT_GE(j[key].get<double>(), 0.0) << key;
    EXPECT_LE(j[key].get<double>(), 1.0) << key;
  }
  EXPECT_TRUE(std::filesystem::exists(dir + "/calibration.png"));
  EXPECT_NE(RunCli("eval --data " + testing::SharedData() + "/av2 --predictor lane-following --targets every", &text), 0);
}

// Across machines (issue 16): 3 parts' files merge into the report one run gives, byte for
// byte but its run time; a missing or repeated part is refused naming it.
TEST(EvaluateDataset, ThreePartsMergeIntoTheWholeReport) {
  const std::string data = testing::SharedData() + "/av2";
  predict::LaneFollowingPredictor predictor;
  EvalOptions options;
  options.targets = EvalTargets::kScored;
  PredictorSource source(predictor, options.targets);
  const EvalReport whole = EvaluateDataset(data, {}, options, source);
  ASSERT_EQ(whole.scenes.size(), 4u);
  const std::string dir = testing::TempDir("eval_parts");
  std::vector<std::string> files;
  for (int p = 0; p < 3; ++p) {
    options.part = p;
    options.parts = 3;
    const EvalReport part = EvaluateDataset(data, {}, options, source);
    EXPECT_EQ(part.scenes.size(), p == 0 ? 2u : 1u);
    files.push_back(dir + "/part" + std::to_string(p) + ".json");
    std::ofstream(files.back()) << EvalPartJson(part, options);
  }
  auto strip = [](const EvalReport& r) {
    nlohmann::json j = nlohmann::json::parse(ReportJson(r));
    j.erase("seconds");
    return j;
  };
  const EvalReport merged = MergeEvalParts({files[2], files[0], files[1]});
  EXPECT_EQ(strip(merged).dump(), strip(whole).dump());
  EXPECT_EQ(ReportTable(merged), ReportTable(whole));
  auto message = [](const std::vector<std::string>& f) -> std::string {
    try {
      MergeEvalParts(f);
    } catch (const Error& e) {
      return e.what();
    }
    return "no error";
  };
  EXPECT_NE(message({files[0], files[2]}).find("part 1 of 3 is missing"), std::string::npos);
  EXPECT_NE(message({files[0], files[0], files[1]}).find("given twice"), std::string::npos);
  std::ofstream(dir + "/bad.json") << "{\"format\": \"other\"}";
  EXPECT_NE(message({dir + "/bad.json"}).find("bad.json"), std::string::npos);
}

}  // namespace
}  // namespace cogdrive::eval
