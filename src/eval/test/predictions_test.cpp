// The predictions JSON format: exact round trip and precise messages for bad files.
#include <gtest/gtest.h>

#include <fstream>

#include "cogdrive/core/error.h"
#include "cogdrive/eval/predictions.h"
#include "test_data.h"

namespace cogdrive::eval {
namespace {

std::string Message(const std::string& text) {
  try {
    ParsePredictions(text, "preds.json");
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

void ExpectMessage(const std::string& text, const std::vector<std::string>& parts) {
  const std::string m = Message(text);
  for (const auto& p : parts) EXPECT_NE(m.find(p), std::string::npos) << "'" << p << "' not in: " << m;
}

TEST(PredictionsJson, RoundTripsExactly) {
  PredictionSet set;
  set["scene-1"]["42"] = {{0.1, 0.2, 0.7},
                          {{{0.1 + 0.2, -1e-7}, {123456.789012345, 3.0}},
                           {{1.0 / 3.0, 2.0 / 3.0}, {5, 6}},
                           {{-0.0, 1e300}, {7, 8}}}};
  set["scene-1"]["AV"] = {{0.5, 0.25, 0.25}, {{{1, 2}, {3, 4}}, {{5, 6}, {7, 8}}, {{9, 10}, {11, 12}}}};
  set["scene-2"]["7"] = {{1.0}, {{{4113.25, 1027.5}}}};
  const std::string path = testing::TempDir("predictions_round_trip") + "/p.json";
  WritePredictions(path, set);
  const PredictionSet back = ReadPredictions(path);
  ASSERT_EQ(back.size(), 2u);
  for (const auto& [sid, scene] : set)
    for (const auto& [tid, track] : scene) {
      const TrackPrediction& b = back.at(sid).at(tid);
      EXPECT_EQ(b.probabilities, track.probabilities);
      ASSERT_EQ(b.trajectories.size(), track.trajectories.size());
      for (size_t k = 0; k < track.trajectories.size(); ++k)
        for (size_t t = 0; t < track.trajectories[k].size(); ++t) {
          EXPECT_EQ(b.trajectories[k][t].x, track.trajectories[k][t].x);
          EXPECT_EQ(b.trajectories[k][t].y, track.trajectories[k][t].y);
        }
    }
}

TEST(PredictionsJson, BadFilesNameTheScenarioTrackAndField) {
  const std::string ok_traj = R"("trajectories": [[[0, 0], [1, 1]]])";
  ExpectMessage("{\"s1\": {\"a\": {\"probabilities\": [NaN], " + ok_traj + "}}}",
                {"preds.json", "not valid JSON"});
  ExpectMessage("{\"s1\": {\"a\": {\"probabilities\": [1e999], " + ok_traj + "}}}",
                {"preds.json", "not valid JSON"});
  ExpectMessage("[1, 2]", {"preds.json", "expected an object"});
  ExpectMessage(R"({"s1": []})", {"preds.json: scenario s1", "expected an object"});
  ExpectMessage("{\"s1\": {\"a\": {\"probabilities\": \"0.5\", " + ok_traj + "}}}",
                {"preds.json: scenario s1, track a, probabilities", "string"});
  ExpectMessage("{\"s1\": {\"a\": {" + ok_traj + "}}}", {"scenario s1, track a, probabilities: missing"});
  ExpectMessage("{\"s1\": {\"a\": {\"probabilities\": [-0.5], " + ok_traj + "}}}",
                {"track a, probabilities[0]", ">= 0"});
  ExpectMessage("{\"s1\": {\"a\": {\"probabilities\": [0.0], " + ok_traj + "}}}", {"probabilities", "all zero"});
  ExpectMessage(R"({"s1": {"a": {"probabilities": [0.5, 0.5], "trajectories": [[[0, 0]]]}}})",
                {"track a, trajectories", "1 modes but 2 probabilities"});
  ExpectMessage(R"({"s1": {"a": {"probabilities": [0.5, 0.5], "trajectories": [[[0, 0]], [[0, 0], [1, 1]]]}}})",
                {"track a, trajectories[1]", "2 steps but mode 0 has 1"});
  ExpectMessage(R"({"s1": {"a": {"probabilities": [1], "trajectories": [[[0, 0], [1, 1, 1]]]}}})",
                {"track a, trajectories[0][1]", "expected [x, y]"});
  ExpectMessage(R"({"s1": {"a": {"probabilities": [1], "trajectories": [[[0, null]]]}}})",
                {"track a, trajectories[0][0][1]", "expected a number, got null"});
  ExpectMessage(R"({"s1": {"a": {"probabilities": [1], "trajectories": [[[0, 0]]]},
                           "b": {"probabilities": [0.5, 0.5], "trajectories": [[[0, 0]], [[0, 0]]]}}})",
                {"scenario s1, track b, probabilities", "2 modes but track a has 1"});
  EXPECT_THROW(ReadPredictions(testing::TempDir("predictions_missing") + "/none.json"), InputError);
}


// A forecast's tracks take their own (marginal) probabilities where the predictor gives them,
// else the joint ones.
TEST(PredictionsJson, FromForecastKeepsPerAgentProbabilities) {
  JointForecast f;
  f.mode_probabilities = {0.7, 0.3};
  for (const char* id : {"focal", "other"}) {
    AgentForecastTrack a;
    a.id = id;
    a.modes = {{ForecastState{1, 2, 0}}, {ForecastState{3, 4, 0}}};
    f.agents.push_back(a);
  }
  f.agents[1].mode_probabilities = {0.2, 0.8};
  const ScenePrediction p = FromForecast(f);
  EXPECT_EQ(p.at("focal").probabilities, (std::vector<double>{0.7, 0.3}));
  EXPECT_EQ(p.at("other").probabilities, (std::vector<double>{0.2, 0.8}));
}

}  // namespace
}  // namespace cogdrive::eval
