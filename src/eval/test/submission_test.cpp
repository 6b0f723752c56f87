// The Argoverse 2 submission (submission.h): round trips, the schema on disk, the focal rule,
// refusals with their messages, and the CLI on the real scenes (JSON and Parquet agree).
#include "cogdrive/eval/submission.h"

#include <gtest/gtest.h>

#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"
#include "cogdrive/io/parquet.h"
#include "cogdrive/io/parquet_writer.h"
#include "test_cli.h"
#include "test_data.h"
#include "test_errors.h"

namespace cogdrive::eval {
namespace {

namespace pq = io::parquet;

Trajectory Line(double x0, double y0, int steps) {
  Trajectory t;
  for (int s = 0; s < steps; ++s) t.push_back({x0 + 0.5 * s, y0 - 0.25 * s});
  return t;
}

// Two scenarios: "s1" with tracks "7" and "10" (K = 3, probabilities 1:2:1, T = 4), "s0" with
// one track (K = 1).
PredictionSet Sample() {
  PredictionSet set;
  for (const char* track : {"7", "10"}) {
    TrackPrediction& t = set["s1"][track];
    t.probabilities = {1.0, 2.0, 1.0};
    for (int k = 0; k < 3; ++k) t.trajectories.push_back(Line(100.0 * k + (track[0] - '0'), -3.0 * k, 4));
  }
  set["s0"]["42"] = {{0.5}, {Line(1e6, -1e6, 4)}};
  return set;
}

std::string ErrorOf(const std::function<void()>& f) { return testing::ErrorMessageOf<Error>(f); }

class SubmissionCodecTest : public ::testing::TestWithParam<pq::WriteCodec> {};

TEST_P(SubmissionCodecTest, RoundTripNormalisesTheScenarioProbabilities) {
  // One folder per codec: ctest runs the two instances at once, in two processes.
  const std::string path =
      testing::TempDir("submission_roundtrip_" + std::to_string(static_cast<int>(GetParam()))) + "/s.parquet";
  SubmissionOptions options;
  options.codec = GetParam();
  const SubmissionSummary summary = WriteSubmission(path, Sample(), options);
  EXPECT_EQ(summary.num_scenarios, 2);
  EXPECT_EQ(summary.num_tracks, 3);
  EXPECT_EQ(summary.num_rows, 7);  // 3 + 3 + 1
  const PredictionSet back = ReadSubmission(path);
  PredictionSet want = Sample();
  for (auto& [track, t] : want["s1"]) t.probabilities = {0.25, 0.5, 0.25};
  want["s0"]["42"].probabilities = {1.0};
  ASSERT_EQ(back.size(), 2u);
  for (const auto& [s, scene] : want) {
    ASSERT_EQ(back.at(s).size(), scene.size()) << s;
    for (const auto& [a, t] : scene) {
      const TrackPrediction& got = back.at(s).at(a);
      EXPECT_EQ(got.probabilities, t.probabilities) << s << " " << a;
      ASSERT_EQ(got.trajectories.size(), t.trajectories.size());
      for (size_t k = 0; k < t.trajectories.size(); ++k)
        for (size_t i = 0; i < t.trajectories[k].size(); ++i) {
          EXPECT_EQ(got.trajectories[k][i].x, t.trajectories[k][i].x);
          EXPECT_EQ(got.trajectories[k][i].y, t.trajectories[k][i].y);
        }
    }
  }
  EXPECT_EQ(LoadPredictions(path).size(), 2u);  // by extension
}

INSTANTIATE_TEST_SUITE_P(Codecs, SubmissionCodecTest,
                         ::testing::Values(pq::WriteCodec::kSnappy, pq::WriteCodec::kUncompressed),
                         [](const auto& info) {
                           return info.param == pq::WriteCodec::kSnappy ? "Snappy" : "Uncompressed";
                         });

// The file as the project's reader sees it: av2-api's column order, one row per mode.
TEST(SubmissionTest, OnDiskSchemaAndRowLayout) {
  const std::string path = testing::TempDir("submission_schema") + "/s.parquet";
  WriteSubmission(path, Sample());
  const pq::Reader reader(path);
  ASSERT_EQ(reader.columns().size(), 5u);
  for (int i = 0; i < 5; ++i) EXPECT_EQ(reader.columns()[i].name, kSubmissionColumns[i]);
  EXPECT_EQ(reader.columns()[0].type, pq::PhysicalType::kByteArray);
  EXPECT_EQ(reader.columns()[2].type, pq::PhysicalType::kDouble);
  EXPECT_TRUE(reader.columns()[3].list);
  EXPECT_TRUE(reader.columns()[4].list);
  EXPECT_EQ(reader.num_rows(), 7);
  // Sorted scenarios, then sorted tracks ("10" < "7"), then modes.
  EXPECT_EQ(reader.ReadColumn("scenario_id").strings,
            (std::vector<std::string>{"s0", "s1", "s1", "s1", "s1", "s1", "s1"}));
  EXPECT_EQ(reader.ReadColumn("track_id").strings, (std::vector<std::string>{"42", "10", "10", "10", "7", "7", "7"}));
  EXPECT_EQ(reader.ReadColumn("probability").doubles, (std::vector<double>{1.0, 0.25, 0.5, 0.25, 0.25, 0.5, 0.25}));
  const pq::Column y = reader.ReadColumn("predicted_trajectory_y");
  EXPECT_EQ(y.offsets, (std::vector<int64_t>{0, 4, 8, 12, 16, 20, 24, 28}));
  EXPECT_EQ(y.doubles[8], -3.0);  // track 10, mode 1, step 0
}

TEST(SubmissionTest, FocalRuleForDifferingProbabilities) {
  PredictionSet set = Sample();
  set["s1"]["7"].probabilities = {3.0, 0.0, 1.0};
  const std::string path = testing::TempDir("submission_focal") + "/s.parquet";
  EXPECT_EQ(ErrorOf([&] { WriteSubmission(path, set); }),
            path + ": scenario s1, track 7, probabilities: differ from track 10's, and no focal track is given for the "
                   "scenario (SubmissionOptions::focal_track_ids)");
  SubmissionOptions options;
  options.focal_track_ids["s1"] = "7";
  WriteSubmission(path, set, options);
  const PredictionSet back = ReadSubmission(path);
  EXPECT_EQ(back.at("s1").at("10").probabilities, (std::vector<double>{0.75, 0.0, 0.25}));
  EXPECT_EQ(back.at("s1").at("7").probabilities, (std::vector<double>{0.75, 0.0, 0.25}));
  options.focal_track_ids["s1"] = "99";
  EXPECT_EQ(ErrorOf([&] { WriteSubmission(path, set, options); }),
            path + ": scenario s1, track 99: the focal track has no prediction");
  set = Sample();
  set["s1"]["7"].trajectories.pop_back();
  EXPECT_EQ(ErrorOf([&] { WriteSubmission(path, set); }),
            path + ": scenario s1, track 7, trajectories: 2 modes but the scenario has 3 probabilities");
  set = Sample();
  set["s0"]["42"].trajectories[0][2].x = std::nan("");
  EXPECT_EQ(ErrorOf([&] { WriteSubmission(path, set); }),
            path + ": scenario s0, track 42, trajectories[0][2]: expected finite x, y");
}

// Hand-made submissions through the writer: one row per entry.
struct Row {
  std::string scenario, track;
  double p;
  std::vector<double> x, y;
};
std::vector<uint8_t> FileOf(const std::vector<Row>& rows, const std::function<void(std::vector<pq::WriteColumn>&)>& edit = {}) {
  std::vector<std::string> s, a;
  std::vector<double> p;
  std::vector<std::vector<double>> x, y;
  for (const Row& r : rows) s.push_back(r.scenario), a.push_back(r.track), p.push_back(r.p), x.push_back(r.x), y.push_back(r.y);
  std::vector<pq::WriteColumn> columns = {pq::WriteColumn::String("scenario_id", s), pq::WriteColumn::String("track_id", a),
                                          pq::WriteColumn::Double("probability", p),
                                          pq::WriteColumn::DoubleList("predicted_trajectory_x", x),
                                          pq::WriteColumn::DoubleList("predicted_trajectory_y", y)};
  if (edit) edit(columns);
  return pq::EncodeFile(columns);
}
std::string ReadError(const std::vector<uint8_t>& bytes) {
  return ErrorOf([&] { ReadSubmission(pq::Reader("bad.parquet", bytes)); });
}

TEST(SubmissionTest, ReadKeepsFileOrderAndGroupsInterleavedRows) {
  // Rows of tracks a and b interleaved, modes in file order (not sorted by probability).
  const std::vector<Row> rows = {{"s", "a", 0.25, {1}, {2}}, {"s", "b", 0.25, {3}, {4}},
                                 {"s", "a", 0.75, {5}, {6}}, {"s", "b", 0.75, {7}, {8}}};
  const PredictionSet set = ReadSubmission(pq::Reader("ok.parquet", FileOf(rows)));
  EXPECT_EQ(set.at("s").at("a").probabilities, (std::vector<double>{0.25, 0.75}));
  EXPECT_EQ(set.at("s").at("b").trajectories[1][0].x, 7.0);
  EXPECT_EQ(set.at("s").at("a").trajectories[1][0].y, 6.0);
}

TEST(SubmissionTest, RefusesBadFilesNamingFileAndField) {
  const Row a0{"s", "a", 0.5, {1, 2}, {3, 4}}, a1{"s", "a", 0.5, {5, 6}, {7, 8}};
  EXPECT_EQ(ReadError(FileOf({a0, a1, {"s", "b", 0.25, {1, 2}, {3, 4}}, {"s", "b", 0.75, {1, 2}, {3, 4}}})),
            "bad.parquet: scenario s, track b, row 2, probability: mode 0 has probability 0.250000 but track a (row 0) "
            "has 0.500000 (the probability of world k is the scenario's, the same for every track)");
  EXPECT_EQ(ReadError(FileOf({a0, a1, {"s", "b", 0.5, {1, 2}, {3, 4}}})),
            "bad.parquet: scenario s, track b, row 2: 1 modes (rows) but track a has 2 (every track of a scenario needs "
            "the same K)");
  EXPECT_EQ(ReadError(FileOf({a0, {"s", "a", 0.4, {5, 6}, {7, 8}}})),
            "bad.parquet: scenario s, track a, row 0, probability: the scenario's probabilities sum to 0.900000, "
            "expected 1");
  EXPECT_EQ(ReadError(FileOf({a0, {"s", "a", 0.5, {5, 6}, {7}}})),
            "bad.parquet: scenario s, track a, row 1: 2 x values but 1 y values");
  EXPECT_EQ(ReadError(FileOf({a0, {"s", "a", 0.5, {5, 6, 7}, {7, 8, 9}}})),
            "bad.parquet: scenario s, track a, row 1, predicted_trajectory_x: 3 steps but the track's row 0 (mode 0) has 2");
  EXPECT_EQ(ReadError(FileOf({a0, {"s", "a", 0.5, {}, {}}})),
            "bad.parquet: scenario s, track a, row 1, predicted_trajectory_x: empty list (need T >= 1 points)");
  EXPECT_EQ(ReadError(FileOf({a0, {"s", "a", 0.5, {5, std::nan("")}, {7, 8}}})),
            "bad.parquet: scenario s, track a, row 1, predicted_trajectory_x[1]: expected a finite number");
  EXPECT_EQ(ReadError(FileOf({a0, {"s", "a", -0.5, {5, 6}, {7, 8}}})),
            "bad.parquet: scenario s, track a, row 1, probability: expected a finite probability >= 0, got -0.500000");
  // A null list.
  EXPECT_EQ(ReadError(FileOf({a0, a1},
                             [](std::vector<pq::WriteColumn>& c) {
                               c[4] = pq::WriteColumn::OptionalDoubleList("predicted_trajectory_y",
                                                                          {std::vector<double>{3, 4}, std::nullopt});
                             })),
            "bad.parquet: scenario s, track a, row 1, predicted_trajectory_y: null list");
  // Missing column, wrong types.
  EXPECT_EQ(ReadError(FileOf({a0, a1}, [](std::vector<pq::WriteColumn>& c) { c.pop_back(); })),
            "bad.parquet: column predicted_trajectory_y: missing (a submission has the columns scenario_id, track_id, "
            "probability, predicted_trajectory_x, predicted_trajectory_y)");
  EXPECT_EQ(ReadError(FileOf({a0, a1}, [](std::vector<pq::WriteColumn>& c) {
              c[2] = pq::WriteColumn::Int64("probability", {1, 1});
            })),
            "bad.parquet: column probability: expected DOUBLE, got INT64");
  EXPECT_EQ(ReadError(FileOf({a0, a1}, [](std::vector<pq::WriteColumn>& c) {
              c[3] = pq::WriteColumn::Double("predicted_trajectory_x", {1, 2});
            })),
            "bad.parquet: column predicted_trajectory_x: expected a LIST of DOUBLE, got DOUBLE");
  EXPECT_EQ(ReadError(FileOf({a0, a1}, [](std::vector<pq::WriteColumn>& c) {
              c[1] = pq::WriteColumn::DoubleList("track_id", {{1}, {2}});
            })),
            "bad.parquet: column track_id: expected BYTE_ARRAY (string), got a LIST of DOUBLE");
  // Truncated: every prefix of a good file is refused with an InputError naming it.
  const std::vector<uint8_t> good = FileOf({a0, a1});
  for (size_t n = 0; n < good.size(); ++n) {
    try {
      ReadSubmission(pq::Reader("cut.parquet", std::vector<uint8_t>(good.begin(), good.begin() + n)));
      ADD_FAILURE() << n << " bytes read";
    } catch (const InputError& e) {
      EXPECT_EQ(e.file(), "cut.parquet") << n;
      EXPECT_FALSE(e.field().empty()) << n;
    }
  }
  const std::string path = testing::TempDir("submission_truncated") + "/t.parquet";
  WriteFileAtomic(path, std::string(good.begin(), good.begin() + good.size() / 2));
  EXPECT_EQ(ErrorOf([&] { ReadSubmission(path); }).rfind(path + ": footer: ", 0), 0u);
}

// The CLI on the real scenes: the lane-following predictions saved as JSON and as a
// submission give the same report (every key but source and seconds, compared exactly).
TEST(SubmissionCli, JsonAndParquetPredictionsScoreTheSame) {
  if (std::string(COGDRIVE_CLI).empty()) GTEST_SKIP() << "module test binary: no CLI";
  const std::string dir = testing::TempDir("submission_cli");
  const std::string data = testing::SharedData() + "/av2";
  std::string text;
  for (const char* file : {"p.json", "p.parquet"}) {
    ASSERT_EQ(testing::RunCli("eval --data " + data + " --predictor lane-following --no-progress --save-predictions " +
                                  dir + "/" + file,
                              &text),
              0)
        << text;
  }
  nlohmann::json reports[2];
  for (int i = 0; i < 2; ++i) {
    ASSERT_EQ(testing::RunCli("eval --data " + data + " --json --no-progress --predictions " + dir +
                                  (i == 0 ? "/p.json" : "/p.parquet"),
                              &text),
              0)
        << text;
    reports[i] = nlohmann::json::parse(text.substr(0, text.find('\n')));
    reports[i].erase("source");
    reports[i].erase("seconds");
  }
  EXPECT_EQ(reports[0]["num_scenes"], 4);
  EXPECT_EQ(reports[0].dump(), reports[1].dump());
  // The submission holds every predicted track with the focal's probabilities, normalised.
  const PredictionSet json = ReadPredictions(dir + "/p.json"), parquet = ReadSubmission(dir + "/p.parquet");
  ASSERT_EQ(json.size(), parquet.size());
  for (const auto& [s, scene] : json) {
    ASSERT_EQ(parquet.at(s).size(), scene.size()) << s;
    for (const auto& [a, t] : scene) {
      EXPECT_EQ(parquet.at(s).at(a).trajectories.size(), t.trajectories.size());
      double sum = 0;
      for (double p : parquet.at(s).at(a).probabilities) sum += p;
      EXPECT_NEAR(sum, 1.0, 1e-12);
    }
  }
}

}  // namespace
}  // namespace cogdrive::eval
