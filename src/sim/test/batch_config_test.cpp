#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "cogdrive/core/error.h"
#include "cogdrive/sim/batch.h"

namespace cogdrive::sim {
namespace {

TEST(TargetSpeedFor, OneSpeedForEverySceneOrTheFirstMatchingPrefixElseTheStar) {
  EXPECT_EQ(TargetSpeedFor("", "abc"), -1.0);
  EXPECT_EQ(TargetSpeedFor("7.5", "abc"), 7.5);
  const std::string spec = "ab=4,a=6,*=8";
  EXPECT_EQ(TargetSpeedFor(spec, "abc"), 4.0);
  EXPECT_EQ(TargetSpeedFor(spec, "axy"), 6.0);
  EXPECT_EQ(TargetSpeedFor(spec, "zzz"), 8.0);
  EXPECT_EQ(TargetSpeedFor("ab=4", "zzz"), -1.0);  // no entry, no star: auto
}

TEST(TargetSpeedFor, MalformedSpecsThrowNamingTheFlag) {
  for (const char* spec : {"fast", "-1", "a=", "=3", "a=3,,b=4", "inf", "a=nan"}) {
    try {
      TargetSpeedFor(spec, "zzz");  // as the CLI checks a spec: matching no prefix, every entry read
      ADD_FAILURE() << spec << " accepted";
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("--target-speed"), std::string::npos) << e.what();
    }
  }
}

TEST(SelectVariants, CompareGivesTheThreeStandardVariants) {
  const auto with_model = SelectVariants(true, "model", {}, {});
  ASSERT_EQ(with_model.size(), 3u);
  EXPECT_EQ(with_model[0].predictor, "model");
  EXPECT_EQ(with_model[1].predictor, "lane-following");
  EXPECT_EQ(with_model[2].planner, PlannerVariant::kSingleMode);
  const auto without = SelectVariants(true, "lane-following", {}, {});
  EXPECT_EQ(without[1].predictor, "constant-velocity");
}

TEST(SelectVariants, EveryPredictorTimesEveryPlannerElseTheMainOnTheTree) {
  const auto v = SelectVariants(false, "model", {"lane-following", "constant-velocity"}, {"tree", "single-mode"});
  ASSERT_EQ(v.size(), 4u);
  EXPECT_EQ(v[1].predictor, "lane-following");
  EXPECT_EQ(v[1].planner, PlannerVariant::kSingleMode);
  EXPECT_EQ(v[2].predictor, "constant-velocity");
  const auto main_only = SelectVariants(false, "model", {}, {});
  ASSERT_EQ(main_only.size(), 1u);
  EXPECT_EQ(main_only[0].predictor, "model");
  EXPECT_EQ(main_only[0].planner, PlannerVariant::kTree);
  EXPECT_THROW(SelectVariants(false, "model", {}, {"bush"}), ConfigError);
}

TEST(BatchConfigJson, RecordsTheVariantsAndTheFlagsAsGiven) {
  BatchOptions batch;
  batch.paths = {"data/av2"};
  const auto j = nlohmann::json::parse(
      BatchConfigJson(batch, {{"m.pt", PlannerVariant::kSingleMode}}, "", "map", "idm"));
  EXPECT_EQ(j["paths"][0], "data/av2");
  EXPECT_EQ(j["variants"][0]["predictor"], "m.pt");
  EXPECT_EQ(j["variants"][0]["planner"], "single-mode");
  EXPECT_EQ(j["route_source"], "map");
  EXPECT_EQ(j["agents"], "idm");
  EXPECT_EQ(j["target_speed"], "auto (logged speed clamped to [3, 15] m/s)");
  EXPECT_EQ(j["planner"]["horizon_steps"], batch.sim.planner.horizon_steps);
}

}  // namespace
}  // namespace cogdrive::sim
