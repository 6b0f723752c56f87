#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <type_traits>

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
  EXPECT_EQ(j["target_speed"], "auto (logged speed clamped to [3 m/s, the lane's limit], or to [8, 15] m/s where the map has none)");
  EXPECT_EQ(j["planner"]["horizon_steps"], batch.sim.planner.horizon_steps);
}

// Every field of `o` changed through its field list (a distinct value per field), or compared.
template <class Options>
int Perturb(Options* o) {
  int n = 0;
  o->ForEachField([&](const char*, auto& v) {
    using T = std::decay_t<decltype(v)>;
    ++n;
    if constexpr (std::is_same_v<T, bool>) v = !v;
    else if constexpr (std::is_same_v<T, int>) v += 1;
    else if constexpr (std::is_same_v<T, double>) v = v * 0.9 + 0.0001 * n;
    else v = planner::QpBackendType::kIpopt;
  });
  return n;
}
template <class Options>
std::vector<std::string> Differences(const Options& a, const Options& b) {
  std::vector<std::pair<std::string, double>> va, vb;
  auto collect = [](auto* out) {
    return [out](const char* name, const auto& v) { out->push_back({name, static_cast<double>(v)}); };
  };
  a.ForEachField(collect(&va));
  b.ForEachField(collect(&vb));
  std::vector<std::string> diff;
  for (size_t i = 0; i < va.size(); ++i)
    if (va[i].second != vb[i].second) diff.push_back(va[i].first);
  return diff;
}

std::string WriteTemp(const std::string& name, const std::string& text) {
  const std::string path = (std::filesystem::temp_directory_path() / ("cogdrive_cfg_" + name + ".json")).string();
  std::ofstream(path) << text;
  return path;
}

TEST(ConfigFile, ARunsResolvedPlannerAndIdmSectionsSetEveryField) {
  BatchOptions batch;
  EXPECT_GT(Perturb(&batch.sim.planner), 50);
  EXPECT_GT(Perturb(&batch.sim.idm), 10);
  batch.sim.start_s = 3.0;
  batch.sim.start_at_logged_acceleration = true;
  batch.sim.scene.route_length_m = 170.0;
  // Keep the perturbed options valid where IsValid relates fields.
  batch.sim.planner.horizon_steps = 40;
  batch.sim.planner.branch_time_s = 1.2;
  batch.sim.planner.stop_jerk_mps3 = 0.5 * batch.sim.planner.limits.max_jerk;
  batch.sim.planner.stop_deceleration_mps2 = 0.5 * batch.sim.planner.limits.max_deceleration;
  // The branch grid must divide the steps after T_b: the whole of them is one interval.
  batch.sim.planner.branch_step =
      batch.sim.planner.horizon_steps -
      static_cast<int>(std::lround(batch.sim.planner.branch_time_s / batch.sim.planner.dt_s));
  ASSERT_GT(batch.sim.planner.branch_step, 1);
  const auto resolved = nlohmann::json::parse(BatchConfigJson(batch, {}, "", "log", "log"));
  nlohmann::json file = {{"planner", resolved["planner"]}, {"idm", resolved["idm"]},
                         {"start_s", resolved["start_s"]}, {"scene", resolved["scene"]},
                         {"start_at_logged_acceleration", resolved["start_at_logged_acceleration"]}};
  SimOptions read;
  ApplyConfigFile(WriteTemp("roundtrip", file.dump()), &read);
  EXPECT_TRUE(Differences(read.planner, batch.sim.planner).empty()) << Differences(read.planner, batch.sim.planner)[0];
  EXPECT_TRUE(Differences(read.idm, batch.sim.idm).empty());
  EXPECT_EQ(read.start_s, 3.0);
  EXPECT_TRUE(read.start_at_logged_acceleration);
  EXPECT_EQ(read.scene.route_length_m, 170.0);
  // Only what a file names changes; dotted and nested names are the same key.
  SimOptions some;
  ApplyConfigFile(WriteTemp("some", R"({"planner": {"weights.speed": 3.0, "responsibility": {"excuse_yielding": false}}})"), &some);
  EXPECT_EQ(some.planner.weights.speed, 3.0);
  EXPECT_FALSE(some.planner.responsibility.excuse_yielding);
  EXPECT_EQ(Differences(some.planner, SimOptions{}.planner).size(), 2u);
  planner::PlannerOptions plan;
  ApplyPlannerConfigFile(WriteTemp("plan", R"({"planner": {"backend": "ipopt", "max_branches": 2}})"), &plan);
  EXPECT_EQ(plan.backend, planner::QpBackendType::kIpopt);
  EXPECT_EQ(plan.max_branches, 2);
}

TEST(ConfigFile, BadFilesNameTheFileAndTheKey) {
  const std::pair<const char*, const char*> cases[] = {
      {R"({"planner": {"risk_betaa": 1}})", "planner.risk_betaa: no such planner option"},
      {R"({"planner": {"max_branches": 1.5}})", "planner.max_branches: expected an integer"},
      {R"({"planner": {"responsibility": {"excuse_yielding": 1}}})", "planner.responsibility.excuse_yielding: expected true or false"},
      {R"({"planner": {"backend": "qp"}})", "planner.backend: expected \"tree\" or \"ipopt\""},
      {R"({"planner": {"dt_s": -0.1}})", "dt_s: must be > 0"},
      {R"({"idm": {"max_accel": 1}})", "idm.max_accel: no such IDM option"},
      {R"({"agents": "idm"})", "agents: not an option a config file sets"},
      {R"([1, 2])", "expected a JSON object"},
      {R"({"planner": )", "not valid JSON"},
  };
  for (const auto& [text, expected] : cases) {
    const std::string path = WriteTemp("bad", text);
    SimOptions o;
    try {
      ApplyConfigFile(path, &o);
      ADD_FAILURE() << text << " accepted";
    } catch (const Error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(path), std::string::npos) << what;
      EXPECT_NE(what.find(expected), std::string::npos) << what;
    }
  }
  planner::PlannerOptions p;
  EXPECT_THROW(ApplyPlannerConfigFile(WriteTemp("plan_only", R"({"start_s": 3})"), &p), ConfigError);
}

}  // namespace
}  // namespace cogdrive::sim
