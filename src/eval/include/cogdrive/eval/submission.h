// cogdrive/eval/submission.h — the Argoverse 2 motion-forecasting challenge submission, a
// Parquet file, written from and read into a PredictionSet (predictions.h).
//
// The format is what av2-api's ChallengeSubmission.to_parquet writes
// (src/av2/datasets/motion_forecasting/eval/submission.py: a pandas DataFrame, to_parquet):
// one row per (scenario, track, mode k), columns in this order,
//   scenario_id             string
//   track_id                string
//   probability             double: the scenario's joint probability of world k, the same on
//                           row k of every track of the scenario; they sum to 1 per scenario
//   predicted_trajectory_x  list<double>: the T future x of mode k (T = 60 for Argoverse 2)
//   predicted_trajectory_y  list<double>: the T future y of mode k
// in the map/city frame, metres; future steps only (predictions.h). The k-th row of a track
// (in file order) is its mode k.
//
// What WriteSubmission writes (io/parquet_writer.h): scenario_id and track_id as required
// binary (STRING / UTF8), probability as required double, the trajectories as required
// 3-level LIST<double> (repeated group "list", required double "element"); one row group,
// SNAPPY by default; scenarios and tracks in the PredictionSet's (sorted) order. pandas /
// pyarrow read it as av2-api's to_parquet output (the columns are not nullable: no nulls).
//
// Which probabilities (the focal's, the joint ones): a PredictionSet alone does not say which
// track is a scenario's focal (evaluate.cpp takes it from the scene). So, per scenario:
//   - options.focal_track_ids[scenario] when given: that track's probabilities (it must be
//     in the scenario);
//   - otherwise every track of the scenario must carry the same probabilities (exactly; what
//     a joint-only predictor gives, FromForecast), and those are used. A model with
//     per-agent probabilities needs the focal map.
// Else WriteSubmission throws Error. The probabilities are normalised to sum to 1 (p / sum);
// every track must have K = the scenario's number of probabilities, every mode the same
// T >= 1 finite points; probabilities finite, >= 0, with a positive sum. Errors read
// "PATH: scenario S, track A, FIELD: what was expected".
//
// What ReadSubmission accepts: the five columns by name (others ignored), scenario_id and
// track_id BYTE_ARRAY, probability DOUBLE or FLOAT, the trajectories LIST of DOUBLE or FLOAT
// (required or optional: a null is refused per row); rows grouped by (scenario_id, track_id)
// in file order, mode k = the track's k-th row. Checked (InputError naming the file and
// "scenario S, track A, row R[, column]"): no nulls; x and y of a row the same length T >= 1,
// every mode of a track the same T; finite values; probabilities >= 0; every track of a
// scenario the same K and, mode by mode, exactly the same probability; each scenario's
// probabilities sum to 1 within av2-api's np.isclose (|sum - 1| <= 1e-8 + 1e-5 sum). Every
// track of the result carries the scenario's probabilities. Unlike av2-api's from_parquet,
// which sorts the rows by descending probability before grouping, this keeps the file order
// (mode k stays mode k; the metrics do not depend on the order).
//
// Example:
//   WriteSubmission("submission.parquet", predictions);        // atomic
//   PredictionSet back = ReadSubmission("submission.parquet");
//   PredictionSet any = LoadPredictions("p.parquet");           // or p.json
#pragma once

#include <cstdint>
#include <map>
#include <string>

#include "cogdrive/eval/predictions.h"
#include "cogdrive/io/parquet.h"
#include "cogdrive/io/parquet_writer.h"

namespace cogdrive::eval {

// The column names, in the order written.
inline constexpr const char* kSubmissionColumns[] = {
    "scenario_id", "track_id", "probability", "predicted_trajectory_x", "predicted_trajectory_y"};

struct SubmissionOptions {
  io::parquet::WriteCodec codec = io::parquet::WriteCodec::kSnappy;  // pandas' default
  // scenario id -> its focal track id (the rule at the top); scenarios without an entry need
  // every track to carry the same probabilities.
  std::map<std::string, std::string> focal_track_ids;
};

struct SubmissionSummary {
  int num_scenarios = 0;
  int num_tracks = 0;
  int64_t num_rows = 0;  // sum over tracks of K
  int64_t bytes = 0;     // the file's size
};

// Writes `predictions` as a submission (rules above), atomically. Throws Error.
SubmissionSummary WriteSubmission(const std::string& path, const PredictionSet& predictions,
                                  const SubmissionOptions& options = {});
// Reads and validates a submission (rules above). Throws InputError naming the file.
PredictionSet ReadSubmission(const std::string& path);
// The same from an opened reader (bytes in memory: tests, fuzzing).
PredictionSet ReadSubmission(const io::parquet::Reader& reader);

// Whether `path` names a submission: it ends in ".parquet".
bool IsSubmissionPath(const std::string& path);
// By extension: a submission for ".parquet" (ReadSubmission / WriteSubmission with the
// default options), else the JSON format of predictions.h. Throw as those do.
PredictionSet LoadPredictions(const std::string& path);
// `options` (the focal map) apply to a submission only.
void SavePredictions(const std::string& path, const PredictionSet& predictions,
                     const SubmissionOptions& options = {});

}  // namespace cogdrive::eval
