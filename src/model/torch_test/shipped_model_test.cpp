// The shipped checkpoint against its model card (issue 7): `cogdrive eval` on the real
// Argoverse 2 scenarios in ../shared/data must give exactly the card's numbers, for the model
// and both baselines. The card (models/cogdrive.card.json) is written by tools/model_card.py
// from `cogdrive eval --json` outputs; this test recomputes that slice through the same
// library path (EvaluateDataset + ReportJson, the model on 1 thread, as eval runs it).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "cogdrive/eval/evaluate.h"
#include "cogdrive/model/model_predictor.h"
#include "cogdrive/predict/predictor.h"

namespace cogdrive {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::string Env(const char* name, const char* fallback) {
  const char* v = std::getenv(name);
  return v && *v ? v : fallback;
}

json Evaluate(eval::PredictionSource& source, const std::string& data) {
  eval::EvalReport report = eval::EvaluateDataset(data, {}, eval::EvalOptions{}, source);
  return json::parse(eval::ReportJson(report));
}

// Every number the card and a fresh eval share, equal up to float32 rounding: a mathematically
// equivalent change of the network code or another BLAS kernel moves a metric by ~1e-7 of
// its value (measured: 3e-6 m of 16.4 m); a different model, data or metric moves it by far more.
void ExpectSameMetrics(const json& card, const json& fresh, const std::string& where) {
  static const char* kKeys[] = {"num_scenes", "minADE_1", "minFDE_1", "MR_1", "brier_minFDE_1",
                                "minADE_6", "minFDE_6", "MR_6", "brier_minFDE_6"};
  for (const char* key : kKeys) {
    ASSERT_TRUE(card.contains(key)) << where << ": card has no " << key;
    ASSERT_TRUE(fresh.contains(key)) << where << ": eval has no " << key;
    const double expected = card[key].get<double>();
    EXPECT_NEAR(fresh[key].get<double>(), expected, 1e-5 + 1e-6 * std::abs(expected)) << where << " " << key;
  }
}

TEST(ShippedModel, ReproducesTheCardOnArgoverse2) {
  const fs::path source_dir = COGDRIVE_SOURCE_DIR;  // compile definition (src/model/CMakeLists.txt)
  const fs::path checkpoint = source_dir / "models/cogdrive.pt";
  const fs::path card_path = source_dir / "models/cogdrive.card.json";
  if (!fs::exists(checkpoint) && !fs::exists(card_path)) GTEST_SKIP() << "no shipped model in " << source_dir;
  ASSERT_TRUE(fs::exists(checkpoint)) << "card without checkpoint: " << checkpoint;
  ASSERT_TRUE(fs::exists(card_path)) << "checkpoint without card: " << card_path;
  const std::string data = Env("COGDRIVE_SHARED_DATA", "../shared/data") + "/av2";
  ASSERT_TRUE(fs::exists(data)) << "no shared data at " << data;

  std::ifstream in(card_path);
  const json card = json::parse(in);
  const json& av2 = card.at("eval").at("av2");

  model::ModelPredictor model({checkpoint.string(), "cpu", 1});
  eval::PredictorSource model_source(model);
  const json fresh = Evaluate(model_source, data);
  ExpectSameMetrics(av2.at("model"), fresh, "model");
  for (const auto& [mode, metrics] : av2.at("model").at("by_interaction_mode").items())
    ExpectSameMetrics(metrics, fresh.at("by_interaction_mode").at(mode), "model, mode " + mode);

  for (const char* name : {"constant-velocity", "lane-following"}) {
    auto baseline = predict::MakePredictor(name);
    eval::PredictorSource baseline_source(*baseline);
    ExpectSameMetrics(av2.at(name), Evaluate(baseline_source, data), name);
  }
}

// The INTERACTION-timed model reproduces its card on the INTERACTION test scenario, with no
// timing mismatch; the AV2-timed model on the same windows is counted as a mismatch.
TEST(ShippedModel, InteractionModelFitsInteractionTiming) {
  const fs::path source_dir = COGDRIVE_SOURCE_DIR;
  const fs::path checkpoint = source_dir / "models/cogdrive_interaction.pt";
  const fs::path card_path = source_dir / "models/cogdrive_interaction.card.json";
  if (!fs::exists(checkpoint)) GTEST_SKIP() << "no INTERACTION-timed model in " << source_dir;
  ASSERT_TRUE(fs::exists(card_path)) << "checkpoint without card: " << card_path;
  const std::string data = Env("COGDRIVE_SHARED_DATA", "../shared/data") + "/interaction";
  ASSERT_TRUE(fs::exists(data)) << "no shared data at " << data;
  std::ifstream in(card_path);
  const json card = json::parse(in);

  model::ModelPredictor model({checkpoint.string(), "cpu", 1});
  eval::PredictorSource source(model);
  const json fresh = Evaluate(source, data);
  ExpectSameMetrics(card.at("eval").at("interaction").at("model"), fresh, "interaction model");
  EXPECT_EQ(fresh.at("num_timing_mismatch").get<int>(), 0);

  model::ModelPredictor av2_model({(source_dir / "models/cogdrive.pt").string(), "cpu", 1});
  eval::PredictorSource av2_source(av2_model);
  const json mismatch = Evaluate(av2_source, data);
  EXPECT_EQ(mismatch.at("num_timing_mismatch").get<int>(), mismatch.at("num_scenes").get<int>());
  EXPECT_NE(mismatch.at("timing_mismatch").get<std::string>().find("50 observed + 60 future"), std::string::npos)
      << mismatch.at("timing_mismatch");
}

}  // namespace
}  // namespace cogdrive
