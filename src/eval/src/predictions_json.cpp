#include <cmath>

#include <nlohmann/json.hpp>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"
#include "cogdrive/eval/predictions.h"

namespace cogdrive::eval {

namespace {

using json = nlohmann::json;

const char* TypeName(const json& j) { return j.type_name(); }

double Number(const json& j, const std::string& path, const std::string& field) {
  if (!j.is_number())
    throw InputError(path, field, std::string("expected a number, got ") + TypeName(j));
  const double v = j.get<double>();
  if (!std::isfinite(v)) throw InputError(path, field, "expected a finite number");
  return v;
}

TrackPrediction ParseTrack(const json& j, const std::string& path, const std::string& where) {
  if (!j.is_object())
    throw InputError(path, where, std::string("expected an object with \"probabilities\" and "
                                              "\"trajectories\", got ") + TypeName(j));
  TrackPrediction out;
  const auto p = j.find("probabilities");
  if (p == j.end()) throw InputError(path, where + ", probabilities", "missing");
  if (!p->is_array() || p->empty())
    throw InputError(path, where + ", probabilities",
                     std::string("expected a non-empty array of numbers, got ") +
                         (p->is_array() ? "an empty array" : TypeName(*p)));
  double sum = 0.0;
  for (size_t k = 0; k < p->size(); ++k) {
    const std::string field = where + ", probabilities[" + std::to_string(k) + "]";
    const double v = Number((*p)[k], path, field);
    if (v < 0) throw InputError(path, field, "expected a probability >= 0, got " + std::to_string(v));
    sum += v;
    out.probabilities.push_back(v);
  }
  if (!(sum > 0)) throw InputError(path, where + ", probabilities", "all zero (need a positive sum)");
  const size_t k_modes = out.probabilities.size();

  const auto tr = j.find("trajectories");
  if (tr == j.end()) throw InputError(path, where + ", trajectories", "missing");
  if (!tr->is_array())
    throw InputError(path, where + ", trajectories", std::string("expected an array [K][T][2], got ") + TypeName(*tr));
  if (tr->size() != k_modes)
    throw InputError(path, where + ", trajectories",
                     std::to_string(tr->size()) + " modes but " + std::to_string(k_modes) + " probabilities");
  for (size_t k = 0; k < k_modes; ++k) {
    const json& mode = (*tr)[k];
    const std::string mfield = where + ", trajectories[" + std::to_string(k) + "]";
    if (!mode.is_array() || mode.empty())
      throw InputError(path, mfield, std::string("expected a non-empty array of [x, y] points, got ") +
                                         (mode.is_array() ? "an empty array" : TypeName(mode)));
    if (k > 0 && mode.size() != out.trajectories[0].size())
      throw InputError(path, mfield,
                       std::to_string(mode.size()) + " steps but mode 0 has " +
                           std::to_string(out.trajectories[0].size()));
    Trajectory traj;
    traj.reserve(mode.size());
    for (size_t t = 0; t < mode.size(); ++t) {
      const json& pt = mode[t];
      const std::string pfield = mfield + "[" + std::to_string(t) + "]";
      if (!pt.is_array() || pt.size() != 2)
        throw InputError(path, pfield, std::string("expected [x, y], got ") +
                                           (pt.is_array() ? "an array of " + std::to_string(pt.size())
                                                          : std::string(TypeName(pt))));
      traj.push_back({Number(pt[0], path, pfield + "[0]"), Number(pt[1], path, pfield + "[1]")});
    }
    out.trajectories.push_back(std::move(traj));
  }
  return out;
}

}  // namespace

PredictionSet ParsePredictions(const std::string& text, const std::string& path) {
  json root;
  try {
    root = json::parse(text);
  } catch (const json::exception& e) {  // parse_error, or out_of_range for 1e999
    throw InputError(path, "", std::string("not valid JSON (NaN, Infinity and overflowing numbers are "
                                           "refused): ") + e.what());
  }
  if (!root.is_object())
    throw InputError(path, "", std::string("expected an object {scenario_id: {track_id: ...}}, got ") +
                                   TypeName(root));
  PredictionSet out;
  for (const auto& [scenario_id, scene] : root.items()) {
    const std::string swhere = "scenario " + scenario_id;
    if (!scene.is_object())
      throw InputError(path, swhere, std::string("expected an object {track_id: ...}, got ") + TypeName(scene));
    if (scene.empty()) throw InputError(path, swhere, "no tracks");
    ScenePrediction sp;
    std::string first_track;
    for (const auto& [track_id, track] : scene.items()) {
      const std::string where = swhere + ", track " + track_id;
      TrackPrediction tp = ParseTrack(track, path, where);
      if (!sp.empty() && tp.probabilities.size() != sp.begin()->second.probabilities.size())
        throw InputError(path, where + ", probabilities",
                         std::to_string(tp.probabilities.size()) + " modes but track " + first_track + " has " +
                             std::to_string(sp.begin()->second.probabilities.size()) +
                             " (joint modes need the same K for every track)");
      if (sp.empty()) first_track = track_id;
      sp.emplace(track_id, std::move(tp));
    }
    out.emplace(scenario_id, std::move(sp));
  }
  return out;
}

PredictionSet ReadPredictions(const std::string& path) { return ParsePredictions(ReadFileText(path), path); }

std::string PredictionsToJson(const PredictionSet& predictions) {
  json root = json::object();
  for (const auto& [scenario_id, scene] : predictions) {
    json js = json::object();
    for (const auto& [track_id, track] : scene) {
      json trajectories = json::array();
      for (const auto& mode : track.trajectories) {
        json m = json::array();
        for (const Vec2& p : mode) m.push_back({p.x, p.y});
        trajectories.push_back(std::move(m));
      }
      js[track_id] = {{"probabilities", track.probabilities}, {"trajectories", std::move(trajectories)}};
    }
    root[scenario_id] = std::move(js);
  }
  return root.dump() + "\n";
}

void WritePredictions(const std::string& path, const PredictionSet& predictions) {
  WriteFileAtomic(path, PredictionsToJson(predictions));
}

ScenePrediction FromForecast(const JointForecast& forecast) {
  ScenePrediction out;
  for (const auto& agent : forecast.agents) {
    TrackPrediction tp;
    tp.probabilities = agent.Probabilities(forecast.mode_probabilities);
    bool any_covariance = false;
    for (const auto& mode : agent.modes) {
      Trajectory t;
      std::vector<std::array<double, 3>> c;
      t.reserve(mode.size());
      c.reserve(mode.size());
      for (const auto& s : mode) {
        t.push_back({s.x, s.y});
        c.push_back({s.cov_xx, s.cov_xy, s.cov_yy});
        any_covariance = any_covariance || s.cov_xx != 0.0 || s.cov_yy != 0.0;
      }
      tp.trajectories.push_back(std::move(t));
      tp.covariances.push_back(std::move(c));
    }
    if (!any_covariance) tp.covariances.clear();
    out.emplace(agent.id, std::move(tp));
  }
  return out;
}

}  // namespace cogdrive::eval
