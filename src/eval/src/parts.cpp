// Evaluation split across machines: a part's complete results as JSON and their merge
// (evaluate.h: EvalPartJson, MergeEvalParts).
#include <algorithm>
#include <cmath>
#include <limits>

#include <nlohmann/json.hpp>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"
#include "cogdrive/eval/evaluate.h"

namespace cogdrive::eval {

namespace {

using json = nlohmann::json;
constexpr const char* kFormat = "cogdrive-eval-part-1";

json Num(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }
double Num(const json& j) { return j.is_null() ? std::numeric_limits<double>::quiet_NaN() : j.get<double>(); }

json ToJson(const AgentMetrics& m) {
  return {m.min_ade, m.min_fde, m.brier_min_fde, m.missed, m.best_mode, m.best_probability, m.top_probability, m.top_is_best};
}
AgentMetrics AgentFrom(const json& j) {
  AgentMetrics m;
  m.min_ade = Num(j.at(0));
  m.min_fde = Num(j.at(1));
  m.brier_min_fde = Num(j.at(2));
  m.missed = j.at(3).get<bool>();
  m.best_mode = j.at(4).get<int>();
  m.best_probability = Num(j.at(5));
  m.top_probability = Num(j.at(6));
  m.top_is_best = j.at(7).get<bool>();
  return m;
}
json ToJson(const std::optional<JointMetrics>& m) {
  if (!m) return nullptr;
  return {m->min_joint_ade, m->min_joint_fde, m->best_mode, m->num_agents};
}
std::optional<JointMetrics> JointFrom(const json& j) {
  if (j.is_null()) return std::nullopt;
  JointMetrics m;
  m.min_joint_ade = Num(j.at(0));
  m.min_joint_fde = Num(j.at(1));
  m.best_mode = j.at(2).get<int>();
  m.num_agents = j.at(3).get<int>();
  return m;
}

json ToJson(const SceneResult& r) {
  json j;
  j["id"] = r.scenario_id;
  j["index"] = r.index;
  if (r.excluded) {
    j["excluded"] = *r.excluded;
    return j;
  }
  j["k1"] = ToJson(r.k1);
  j["kk"] = ToJson(r.kk);
  json targets = json::array();
  for (const TargetResult& t : r.targets) {
    json m2 = json::array();
    for (double d : t.mahalanobis2) m2.push_back(Num(d));
    targets.push_back({{"track", t.track_id}, {"k1", ToJson(t.k1)}, {"kk", ToJson(t.kk)}, {"m2", m2}});
  }
  j["targets"] = targets;
  j["joint1"] = ToJson(r.joint1);
  j["jointk"] = ToJson(r.jointk);
  j["joint_incomplete"] = r.joint_incomplete;
  j["layout"] = r.layout;
  j["mode"] = r.interaction_mode;
  j["rare"] = r.rare_tag;
  return j;
}
SceneResult SceneFrom(const json& j) {
  SceneResult r;
  r.scenario_id = j.at("id").get<std::string>();
  r.index = j.at("index").get<long long>();
  if (j.contains("excluded")) {
    r.excluded = j["excluded"].get<std::string>();
    return r;
  }
  r.k1 = AgentFrom(j.at("k1"));
  r.kk = AgentFrom(j.at("kk"));
  for (const json& t : j.at("targets")) {
    TargetResult tr;
    tr.track_id = t.at("track").get<std::string>();
    tr.k1 = AgentFrom(t.at("k1"));
    tr.kk = AgentFrom(t.at("kk"));
    for (const json& d : t.at("m2")) tr.mahalanobis2.push_back(Num(d));
    r.targets.push_back(std::move(tr));
  }
  r.joint1 = JointFrom(j.at("joint1"));
  r.jointk = JointFrom(j.at("jointk"));
  r.joint_incomplete = j.at("joint_incomplete").get<bool>();
  r.layout = j.at("layout").get<std::string>();
  r.interaction_mode = j.at("mode").get<std::string>();
  r.rare_tag = j.at("rare").get<std::string>();
  return r;
}

}  // namespace

std::string EvalPartJson(const EvalReport& report, const EvalOptions& options) {
  json j;
  j["format"] = kFormat;
  j["part"] = options.part;
  j["parts"] = options.parts;
  j["source"] = report.source;
  j["k"] = report.k;
  j["targets"] = ToString(report.targets);
  j["dt_s"] = report.dt_s;
  j["seconds"] = report.seconds;
  j["num_timing_mismatch"] = report.num_timing_mismatch;
  j["timing_mismatch"] = report.timing_mismatch;
  j["timing_mismatch_index"] = report.timing_mismatch_index;
  // dt_s is the first scored scene's: its index decides which part's dt_s the merge keeps.
  j["first_scored_index"] = report.scenes.empty() ? -1 : report.scenes.front().index;
  json load = {{"num_sources", report.load.num_sources}, {"num_scenes", report.load.num_scenes},
               {"num_skipped", report.load.num_skipped}};
  for (const auto& p : report.load.problems) load["problems"].push_back({p.path, p.message});
  for (const auto& w : report.load.warnings) load["warnings"].push_back(w);
  j["load"] = load;
  json scenes = json::array();
  for (const SceneResult& r : report.scenes) scenes.push_back(ToJson(r));
  for (size_t i = 0; i < report.excluded.size(); ++i) {
    SceneResult r;
    r.scenario_id = report.excluded[i].first;
    r.excluded = report.excluded[i].second;
    r.index = i < report.excluded_index.size() ? report.excluded_index[i] : -1;
    scenes.push_back(ToJson(r));
  }
  j["scenes"] = scenes;
  return j.dump() + "\n";
}

EvalReport MergeEvalParts(const std::vector<std::string>& part_files) {
  if (part_files.empty()) throw ConfigError("--merge", "give the part files");
  EvalReport report;
  std::vector<SceneResult> all;
  std::vector<char> seen;
  int parts = -1;
  long long dt_index = -1;
  for (const std::string& path : part_files) {
    const std::string text = ReadFileText(path);  // InputError naming the file
    json j;
    try {
      j = json::parse(text);
    } catch (const json::exception& e) {
      throw InputError(path, "", std::string("not JSON: ") + e.what());
    }
    if (!j.is_object() || j.value("format", "") != kFormat)
      throw InputError(path, "format", std::string("expected \"") + kFormat + "\" (a file of `cogdrive eval --part`)");
    try {
      const int part = j.at("part").get<int>(), n = j.at("parts").get<int>();
      const bool first = parts < 0;
      if (first) {
        parts = n;
        seen.assign(std::max(n, 0), 0);
        report.source = j.at("source").get<std::string>();
        report.k = j.at("k").get<int>();
        const auto targets = ParseEvalTargets(j.at("targets").get<std::string>());
        if (!targets) throw InputError(path, "targets", "unknown");
        report.targets = *targets;
        const json& load = j.at("load");
        report.load.num_sources = load.at("num_sources").get<int>();
        report.load.num_scenes = load.at("num_scenes").get<int>();
        report.load.num_skipped = load.at("num_skipped").get<int>();
        if (load.contains("problems"))
          for (const json& p : load["problems"]) report.load.problems.push_back({p.at(0).get<std::string>(), p.at(1).get<std::string>()});
        if (load.contains("warnings"))
          for (const json& w : load["warnings"]) report.load.warnings.push_back(w.get<std::string>());
      }
      if (n != parts) throw InputError(path, "parts", std::to_string(n) + ", the first file's " + std::to_string(parts));
      if (part < 0 || part >= parts) throw InputError(path, "part", "out of range 0.." + std::to_string(parts - 1));
      if (seen[part]) throw InputError(path, "part", "part " + std::to_string(part) + " given twice");
      seen[part] = 1;
      if (j.at("source").get<std::string>() != report.source || j.at("k").get<int>() != report.k ||
          j.at("targets").get<std::string>() != ToString(report.targets))
        throw InputError(path, "source/k/targets", "differ from the first file's: not parts of one run");
      const long long first_scored = j.at("first_scored_index").get<long long>();
      if (first_scored >= 0 && (dt_index < 0 || first_scored < dt_index))
        dt_index = first_scored, report.dt_s = j.at("dt_s").get<double>();
      report.seconds += j.value("seconds", 0.0);  // the parts' compute time, summed
      const int mismatch = j.at("num_timing_mismatch").get<int>();
      const long long mismatch_index = j.at("timing_mismatch_index").get<long long>();
      if (mismatch > 0 && (report.timing_mismatch_index < 0 || mismatch_index < report.timing_mismatch_index)) {
        report.timing_mismatch = j.at("timing_mismatch").get<std::string>();
        report.timing_mismatch_index = mismatch_index;
      }
      report.num_timing_mismatch += mismatch;
      for (const json& sj : j.at("scenes")) all.push_back(SceneFrom(sj));
    } catch (const json::exception& e) {
      throw InputError(path, "", std::string("malformed part file: ") + e.what());
    }
  }
  for (int p = 0; p < parts; ++p)
    if (!seen[p]) throw ConfigError("--merge", "part " + std::to_string(p) + " of " + std::to_string(parts) + " is missing");
  std::stable_sort(all.begin(), all.end(), [](const SceneResult& a, const SceneResult& b) { return a.index < b.index; });
  for (const SceneResult& r : all) report.Add(r);
  return report;
}

}  // namespace cogdrive::eval
