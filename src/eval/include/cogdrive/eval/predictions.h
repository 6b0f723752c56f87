// cogdrive/eval/predictions.h — predictions made elsewhere (or saved from a predictor), as
// one JSON file, scored by `cogdrive eval --predictions FILE`. (A FILE ending in .parquet is
// an Argoverse 2 challenge submission instead: cogdrive/eval/submission.h, LoadPredictions.)
//
// Format (map/city frame, metres, future steps only: step t is t + 1 steps after the last
// observed step, so T = num_timesteps - num_observed, 60 for Argoverse 2):
//
//   { "<scenario_id>": {
//       "<track_id>": { "probabilities": [p_0, ..., p_{K-1}],
//                       "trajectories":  [[[x, y], ... T points], ... K modes] },
//       ... more tracks (the focal is required; scored agents for the joint metrics) },
//     ... more scenarios }
//
// Rules (checked on read; a violation throws InputError naming the file, and as the field
// "scenario S, track A, <field>[index]", what was expected):
//   - objects and arrays exactly as above; extra keys in a track object are ignored;
//   - probabilities: K >= 1 finite numbers >= 0 with a positive sum (normalised when scored,
//     as av2-api does with normalize=True);
//   - trajectories: K modes (the same K as probabilities), every mode the same T >= 1
//     points, every point two finite numbers;
//   - every track of one scenario has the same K (mode k of every track is joint mode k;
//     the focal's probabilities are the joint ones).
// When scored, T must equal the scene's number of future steps and the focal must be present
// (EvaluateScene throws InputError otherwise). JSON has no NaN: NaN/Infinity literals and
// numbers that overflow a double (1e999) are parse errors.
//
// Example:
//   PredictionSet set = ReadPredictions("preds.json");
//   WritePredictions("copy.json", set);  // atomic; numbers round-trip exactly
#pragma once

#include <array>
#include <map>
#include <string>
#include <vector>

#include "cogdrive/core/forecast.h"
#include "cogdrive/eval/metrics.h"

namespace cogdrive::eval {

struct TrackPrediction {
  std::vector<double> probabilities;     // [K]
  std::vector<Trajectory> trajectories;  // [K][T]
  // [K][T] position covariance (xx, xy, yy), m^2, map frame; empty = none. Only in memory
  // (FromForecast): the file format above carries no covariances.
  std::vector<std::vector<std::array<double, 3>>> covariances{};
};
using ScenePrediction = std::map<std::string, TrackPrediction>;  // track id -> prediction
using PredictionSet = std::map<std::string, ScenePrediction>;    // scenario id -> scene

// Reads and validates a predictions file (rules above). Throws InputError.
PredictionSet ReadPredictions(const std::string& path);
// The same from text; `path` only names the source in messages.
PredictionSet ParsePredictions(const std::string& text, const std::string& path);

// Writes the format above atomically (core/file_util.h). Throws Error on I/O failure.
void WritePredictions(const std::string& path, const PredictionSet& predictions);
std::string PredictionsToJson(const PredictionSet& predictions);

// A forecast as predictions: every agent's modes (positions, and covariances where any is
// non-zero) with the forecast's joint mode probabilities.
ScenePrediction FromForecast(const JointForecast& forecast);

}  // namespace cogdrive::eval
