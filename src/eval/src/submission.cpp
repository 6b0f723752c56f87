// submission.cpp — see submission.h.
#include "cogdrive/eval/submission.h"

#include <cmath>
#include <utility>
#include <vector>

#include "cogdrive/core/error.h"

namespace cogdrive::eval {
namespace {

namespace pq = io::parquet;

std::string Where(const std::string& scenario, const std::string& track) {
  return "scenario " + scenario + ", track " + track;
}

// The probabilities of one scenario (the rule in submission.h), normalised; throws Error.
std::vector<double> ScenarioProbabilities(const std::string& path, const std::string& scenario_id,
                                          const ScenePrediction& scene, const SubmissionOptions& options) {
  const auto fail = [&](const std::string& where, const std::string& why) {
    throw Error(path + ": " + where + ": " + why);
  };
  if (scene.empty()) fail("scenario " + scenario_id, "no tracks");
  const std::vector<double>* p = nullptr;
  if (auto it = options.focal_track_ids.find(scenario_id); it != options.focal_track_ids.end()) {
    auto focal = scene.find(it->second);
    if (focal == scene.end()) fail(Where(scenario_id, it->second), "the focal track has no prediction");
    p = &focal->second.probabilities;
  } else {
    const auto& [first_id, first] = *scene.begin();
    for (const auto& [track_id, track] : scene) {
      if (track.probabilities != first.probabilities) {
        fail(Where(scenario_id, track_id) + ", probabilities",
             "differ from track " + first_id +
                 "'s, and no focal track is given for the scenario (SubmissionOptions::focal_track_ids)");
      }
    }
    p = &first.probabilities;
  }
  if (p->empty()) fail("scenario " + scenario_id + ", probabilities", "none (need K >= 1)");
  double sum = 0;
  for (size_t k = 0; k < p->size(); ++k) {
    if (!(std::isfinite((*p)[k]) && (*p)[k] >= 0))
      fail("scenario " + scenario_id + ", probabilities[" + std::to_string(k) + "]", "expected a finite probability >= 0");
    sum += (*p)[k];
  }
  if (!(sum > 0) || !std::isfinite(sum)) fail("scenario " + scenario_id + ", probabilities", "need a positive finite sum");
  std::vector<double> out(p->size());
  for (size_t k = 0; k < p->size(); ++k) out[k] = (*p)[k] / sum;
  return out;
}

// One track's modes: K of them, each the same T >= 1 finite points; throws Error.
void CheckTrack(const std::string& path, const std::string& where, const TrackPrediction& track, size_t k_modes) {
  const auto fail = [&](const std::string& field, const std::string& why) {
    throw Error(path + ": " + where + ", " + field + ": " + why);
  };
  if (track.trajectories.size() != k_modes)
    fail("trajectories", std::to_string(track.trajectories.size()) + " modes but the scenario has " +
                             std::to_string(k_modes) + " probabilities");
  for (size_t k = 0; k < k_modes; ++k) {
    const Trajectory& t = track.trajectories[k];
    const std::string field = "trajectories[" + std::to_string(k) + "]";
    if (t.empty()) fail(field, "no points (need T >= 1)");
    if (t.size() != track.trajectories[0].size())
      fail(field, std::to_string(t.size()) + " steps but mode 0 has " + std::to_string(track.trajectories[0].size()));
    for (size_t s = 0; s < t.size(); ++s)
      if (!IsFinite(t[s])) fail(field + "[" + std::to_string(s) + "]", "expected finite x, y");
  }
}

// A column of the submission, present and of its shape (parquet::RequireType).
pq::Column ReadShaped(const pq::Reader& reader, const char* name, bool list,
                      std::initializer_list<pq::PhysicalType> types, const char* expected) {
  if (!reader.HasColumn(name))
    throw InputError(reader.name(), std::string("column ") + name,
                     "missing (a submission has the columns scenario_id, track_id, probability, "
                     "predicted_trajectory_x, predicted_trajectory_y)");
  pq::Column c = reader.ReadColumn(name);
  pq::RequireType(reader.name(), c, list, types, expected);
  return c;
}

// Per scenario while reading: the tracks in first-seen order with their first rows.
struct TrackRows {
  std::vector<int64_t> rows;  // file rows of the track, in order: mode k = rows[k]
};

}  // namespace

SubmissionSummary WriteSubmission(const std::string& path, const PredictionSet& predictions,
                                  const SubmissionOptions& options) {
  SubmissionSummary summary;
  std::vector<std::string> scenario_ids, track_ids;
  std::vector<double> probability;
  pq::WriteColumn xs = pq::WriteColumn::DoubleList("predicted_trajectory_x", {});
  pq::WriteColumn ys = pq::WriteColumn::DoubleList("predicted_trajectory_y", {});
  for (const auto& [scenario_id, scene] : predictions) {
    const std::vector<double> p = ScenarioProbabilities(path, scenario_id, scene, options);
    ++summary.num_scenarios;
    for (const auto& [track_id, track] : scene) {
      CheckTrack(path, Where(scenario_id, track_id), track, p.size());
      ++summary.num_tracks;
      for (size_t k = 0; k < p.size(); ++k) {
        scenario_ids.push_back(scenario_id);
        track_ids.push_back(track_id);
        probability.push_back(p[k]);
        for (const Vec2& point : track.trajectories[k]) {
          xs.doubles.push_back(point.x);
          ys.doubles.push_back(point.y);
        }
        xs.offsets.push_back(static_cast<int64_t>(xs.doubles.size()));
        ys.offsets.push_back(static_cast<int64_t>(ys.doubles.size()));
      }
    }
  }
  std::vector<pq::WriteColumn> columns;
  columns.push_back(pq::WriteColumn::String(kSubmissionColumns[0], std::move(scenario_ids)));
  columns.push_back(pq::WriteColumn::String(kSubmissionColumns[1], std::move(track_ids)));
  columns.push_back(pq::WriteColumn::Double(kSubmissionColumns[2], std::move(probability)));
  columns.push_back(std::move(xs));
  columns.push_back(std::move(ys));
  pq::WriterOptions writer;
  writer.codec = options.codec;
  const pq::WriteSummary written = pq::WriteFile(path, columns, writer);
  summary.num_rows = written.num_rows;
  summary.bytes = written.bytes;
  return summary;
}

PredictionSet ReadSubmission(const std::string& path) { return ReadSubmission(pq::Reader(path)); }

PredictionSet ReadSubmission(const pq::Reader& reader) {
  const std::string& file = reader.name();
  const pq::Column scenario = ReadShaped(reader, kSubmissionColumns[0], false, {pq::PhysicalType::kByteArray}, "BYTE_ARRAY (string)");
  const pq::Column track = ReadShaped(reader, kSubmissionColumns[1], false, {pq::PhysicalType::kByteArray}, "BYTE_ARRAY (string)");
  const pq::Column probability =
      ReadShaped(reader, kSubmissionColumns[2], false, {pq::PhysicalType::kDouble, pq::PhysicalType::kFloat}, "DOUBLE");
  const pq::Column xs = ReadShaped(reader, kSubmissionColumns[3], true, {pq::PhysicalType::kDouble, pq::PhysicalType::kFloat}, "a LIST of DOUBLE");
  const pq::Column ys = ReadShaped(reader, kSubmissionColumns[4], true, {pq::PhysicalType::kDouble, pq::PhysicalType::kFloat}, "a LIST of DOUBLE");

  // Group the rows by (scenario, track), keeping file order; every row checked on the way.
  std::map<std::string, std::map<std::string, TrackRows>> groups;
  std::map<std::string, std::string> first_track;  // scenario -> its first track in the file
  const int64_t rows = reader.num_rows();
  for (int64_t r = 0; r < rows; ++r) {
    const std::string where_row = "row " + std::to_string(r);
    if (!scenario.valid[r]) throw InputError(file, where_row + ", scenario_id", "null");
    if (!track.valid[r]) throw InputError(file, where_row + ", track_id", "null");
    const std::string& s = scenario.strings[r];
    const std::string& a = track.strings[r];
    const std::string where = Where(s, a) + ", " + where_row;
    if (!probability.valid[r]) throw InputError(file, where + ", probability", "null");
    const double p = probability.doubles[r];
    if (!(std::isfinite(p) && p >= 0)) throw InputError(file, where + ", probability", "expected a finite probability >= 0, got " + std::to_string(p));
    for (const pq::Column* c : {&xs, &ys}) {
      if (!c->valid[r]) throw InputError(file, where + ", " + c->name, "null list");
      const int64_t n = c->offsets[r + 1] - c->offsets[r];
      if (n < 1) throw InputError(file, where + ", " + c->name, "empty list (need T >= 1 points)");
      for (int64_t i = c->offsets[r]; i < c->offsets[r + 1]; ++i) {
        if (!c->element_valid[i]) throw InputError(file, where + ", " + c->name + "[" + std::to_string(i - c->offsets[r]) + "]", "null");
        if (!std::isfinite(c->doubles[i]))
          throw InputError(file, where + ", " + c->name + "[" + std::to_string(i - c->offsets[r]) + "]", "expected a finite number");
      }
    }
    const int64_t tx = xs.offsets[r + 1] - xs.offsets[r], ty = ys.offsets[r + 1] - ys.offsets[r];
    if (tx != ty)
      throw InputError(file, where, std::to_string(tx) + " x values but " + std::to_string(ty) + " y values");
    TrackRows& g = groups[s][a];
    if (!g.rows.empty()) {
      const int64_t r0 = g.rows.front();
      if (tx != xs.offsets[r0 + 1] - xs.offsets[r0])
        throw InputError(file, where + ", predicted_trajectory_x",
                         std::to_string(tx) + " steps but the track's row " + std::to_string(r0) + " (mode 0) has " +
                             std::to_string(xs.offsets[r0 + 1] - xs.offsets[r0]));
    }
    g.rows.push_back(r);
    first_track.emplace(s, a);
  }

  // Every track of a scenario: the same K, mode by mode the same probability.
  PredictionSet out;
  for (const auto& [s, tracks] : groups) {
    const std::string& a0 = first_track.at(s);
    const std::vector<int64_t>& ref = tracks.at(a0).rows;
    std::vector<double> p;
    double sum = 0;
    for (int64_t r : ref) p.push_back(probability.doubles[r]), sum += probability.doubles[r];
    if (!(std::abs(sum - 1.0) <= 1e-8 + 1e-5 * std::abs(sum)))
      throw InputError(file, Where(s, a0) + ", row " + std::to_string(ref.front()) + ", probability",
                       "the scenario's probabilities sum to " + std::to_string(sum) + ", expected 1");
    ScenePrediction& scene = out[s];
    for (const auto& [a, g] : tracks) {
      if (g.rows.size() != ref.size())
        throw InputError(file, Where(s, a) + ", row " + std::to_string(g.rows.front()),
                         std::to_string(g.rows.size()) + " modes (rows) but track " + a0 + " has " +
                             std::to_string(ref.size()) + " (every track of a scenario needs the same K)");
      TrackPrediction& tp = scene[a];
      tp.probabilities = p;
      for (size_t k = 0; k < g.rows.size(); ++k) {
        const int64_t r = g.rows[k];
        if (probability.doubles[r] != p[k])
          throw InputError(file, Where(s, a) + ", row " + std::to_string(r) + ", probability",
                           "mode " + std::to_string(k) + " has probability " + std::to_string(probability.doubles[r]) +
                               " but track " + a0 + " (row " + std::to_string(ref[k]) + ") has " + std::to_string(p[k]) +
                               " (the probability of world k is the scenario's, the same for every track)");
        Trajectory t;
        t.reserve(static_cast<size_t>(xs.offsets[r + 1] - xs.offsets[r]));
        for (int64_t i = xs.offsets[r], j = ys.offsets[r]; i < xs.offsets[r + 1]; ++i, ++j)
          t.push_back({xs.doubles[i], ys.doubles[j]});
        tp.trajectories.push_back(std::move(t));
      }
    }
  }
  return out;
}

bool IsSubmissionPath(const std::string& path) {
  static const std::string kSuffix = ".parquet";
  return path.size() >= kSuffix.size() && path.compare(path.size() - kSuffix.size(), kSuffix.size(), kSuffix) == 0;
}

PredictionSet LoadPredictions(const std::string& path) {
  return IsSubmissionPath(path) ? ReadSubmission(path) : ReadPredictions(path);
}

void SavePredictions(const std::string& path, const PredictionSet& predictions, const SubmissionOptions& options) {
  if (IsSubmissionPath(path)) {
    WriteSubmission(path, predictions, options);
  } else {
    WritePredictions(path, predictions);
  }
}

}  // namespace cogdrive::eval
