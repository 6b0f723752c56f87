#include "cogdrive/sim/batch.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdio>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"

namespace cogdrive::sim {

namespace {

std::string SafeName(std::string s) {
  for (char& c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.' || c == '+')) c = '_';
  return s;
}

// The summary files and table of a set of runs.
void Summarise(const std::string& out_dir, BatchSummary* s) {
  const auto rows = Aggregate(s->runs);
  s->table = AggregateTable(rows);
  const std::vector<RunMetrics> rare = RareRuns(s->runs);
  if (!rare.empty())
    s->table += "\nscenes with a rare behaviour only (" + std::to_string(rare.size() / std::max<size_t>(s->num_variants, 1)) +
                "):\n" + AggregateTable(Aggregate(rare));
  WriteFileAtomic(out_dir + "/summary.json", AggregateJson(rows, s->runs));
  WriteFileAtomic(out_dir + "/summary.csv", AggregateCsv(s->runs));
}

}  // namespace

bool BatchOptions::IsValid(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (paths.empty()) return fail("paths: give at least one scenario file or folder");
  if (parts < 1 || part < 0 || part >= parts)
    return fail("part/parts: expected 0 <= part < parts, got part " + std::to_string(part) + " of " + std::to_string(parts));
  if (out_dir.empty()) return fail("out_dir: expected a folder");
  if (max_scenes < 0 || pictures < 0) return fail("max_scenes/pictures: expected >= 0");
  return true;
}

BatchSummary RunBatch(const BatchOptions& options, const std::vector<BatchVariant>& variants) {
  std::string why;
  if (!options.IsValid(&why)) throw ConfigError("sim batch", why);
  for (const BatchVariant& v : variants)
    if (!v.predictor) throw ConfigError("sim batch", "a variant without a predictor");
  BatchSummary summary;
  summary.num_variants = variants.size();
  std::filesystem::create_directories(options.out_dir);

  // The scenes, in memory (a few hundred generated scenes are ~100 MB at most).
  std::vector<Scenario> scenes;
  for (const auto& path : options.paths) {
    const auto load = io::ForEachScene(path, options.load, [&](const Scenario& s) {
      if (!options.scenario_ids.empty() &&
          std::find(options.scenario_ids.begin(), options.scenario_ids.end(), s.id) == options.scenario_ids.end())
        return true;
      scenes.push_back(s);
      return options.max_scenes <= 0 || static_cast<int>(scenes.size()) < options.max_scenes;
    });
    if (options.problems) io::ReportLoadProblems(load, *options.problems);
    summary.skipped = summary.skipped || load.num_skipped > 0;
    if (options.max_scenes > 0 && static_cast<int>(scenes.size()) >= options.max_scenes) break;
  }
  if (scenes.empty()) throw Error("no scenes found under the given paths");
  // This part's scenes, with their index in the load order (for the merge).
  std::vector<long long> scene_index;
  {
    std::vector<Scenario> mine;
    for (size_t i = 0; i < scenes.size(); ++i)
      if (static_cast<int>(i % options.parts) == options.part) {
        mine.push_back(std::move(scenes[i]));
        scene_index.push_back(static_cast<long long>(i));
      }
    scenes = std::move(mine);
  }
  nlohmann::ordered_json part_runs = nlohmann::ordered_json::array();
  const std::string agents = ToString(options.sim.agents);
  const auto t0 = std::chrono::steady_clock::now();
  const size_t total = scenes.size() * variants.size();
  size_t done = 0;
  for (size_t vi = 0; vi < variants.size(); ++vi) {
    const BatchVariant& v = variants[vi];
    for (size_t i = 0; i < scenes.size(); ++i) {
      const Scenario& scene = scenes[i];
      SimOptions so = options.sim;
      so.variant = v.planner;
      if (options.target_speed) so.target_speed_mps = options.target_speed(scene.id);
      const bool pictures = static_cast<int>(i) < options.pictures;
      so.keep_cycle_details = pictures;
      // The run's folder: OUT/<scenario>/<predictor>+<planner>[+agents] (run.predictor is the Name()).
      const std::string rel = SafeName(scene.id) + "/" +
                              SafeName(v.predictor->Name() + "+" + ToString(v.planner) +
                                       (so.agents == AgentPolicy::kLog ? "" : "+" + agents));
      const std::string dir = options.out_dir + "/" + rel;
      const std::string done_path = dir + "/metrics.json";
      const nlohmann::ordered_json entry = {{"variant", vi}, {"scene", scene_index[i]}, {"metrics", rel + "/metrics.json"}};
      if (options.resume && std::filesystem::exists(done_path)) {
        summary.runs.push_back(MetricsFromJson(ReadFileText(done_path), done_path));
        part_runs.push_back(entry);
        ++done;
        continue;
      }
      try {
        const SimRun run = RunClosedLoop(scene, *v.predictor, so);
        const RunMetrics m = ComputeMetrics(run);
        std::filesystem::create_directories(dir);
        if (run.no_reference.empty()) {
          WriteFileAtomic(dir + "/trace.csv", TraceCsv(run));
          WriteFileAtomic(dir + "/timing.csv", TimingCsv(run));
        }
        WriteFileAtomic(done_path, MetricsJson(m) + "\n");  // last: it marks the run done (resume)
        if (pictures && run.no_reference.empty()) {
          WriteSnapshotFigure(run, options.picture, dir + "/snapshots.png");
          WriteAnimation(run, options.picture, dir + "/run.gif");
        }
        if (options.lines) *options.lines << MetricsLine(m) << "\n";
        summary.runs.push_back(m);
        part_runs.push_back(entry);
      } catch (const ConfigError&) {
        throw;
      } catch (const Error& e) {
        if (options.problems) *options.problems << "skipped: " << e.what() << "\n";
        summary.skipped = true;
      }
      ++done;
      if (options.progress && total > 1) {
        const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        const double rate = done / std::max(elapsed, 1e-9);
        char line[160];
        std::snprintf(line, sizeof(line), "[%zu/%zu] %.2f runs/s  ETA %.0f s\n", done, total, rate, (total - done) / rate);
        *options.progress << line;
      }
    }
  }
  Summarise(options.out_dir, &summary);
  if (options.parts > 1) {
    nlohmann::ordered_json part;
    part["part"] = options.part;
    part["parts"] = options.parts;
    part["num_variants"] = variants.size();
    part["config"] = options.config_json.empty() ? nlohmann::ordered_json::object()
                                                 : nlohmann::ordered_json::parse(options.config_json);
    part["runs"] = part_runs;
    WriteFileAtomic(options.out_dir + "/part.json", part.dump(1) + "\n");
  }
  return summary;
}

BatchSummary MergeBatch(const std::vector<std::string>& part_dirs, const std::string& out_dir) {
  if (part_dirs.empty()) throw ConfigError("--merge", "give the part folders");
  struct Entry {
    int variant;
    long long scene;
    std::string path;
  };
  std::vector<Entry> entries;
  int parts = -1;
  std::vector<char> seen;
  nlohmann::json config0;
  BatchSummary summary;
  for (const std::string& dir : part_dirs) {
    const std::string path = dir + "/part.json";
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(ReadFileText(path));
    } catch (const nlohmann::json::exception& e) {
      throw InputError(path, "", std::string("not a part file written by `cogdrive sim --part`: ") + e.what());
    }
    if (!j.contains("part") || !j.contains("parts") || !j.contains("runs") || !j.contains("config"))
      throw InputError(path, "part/parts/runs/config", "missing (not written by `cogdrive sim --part`)");
    const int part = j["part"].get<int>(), n = j["parts"].get<int>();
    if (parts < 0) {
      parts = n;
      seen.assign(std::max(n, 0), 0);
      config0 = j["config"];
      summary.num_variants = j.value("num_variants", size_t{1});
    }
    if (n != parts) throw InputError(path, "parts", "is " + std::to_string(n) + ", the first part's " + std::to_string(parts));
    if (part < 0 || part >= parts) throw InputError(path, "part", "out of range 0.." + std::to_string(parts - 1));
    if (seen[part]) throw InputError(path, "part", "part " + std::to_string(part) + " given twice");
    seen[part] = 1;
    if (j["config"] != config0) throw InputError(path, "config", "differs from the first part's: not one split run");
    for (const auto& r : j["runs"])
      entries.push_back({r.at("variant").get<int>(), r.at("scene").get<long long>(), dir + "/" + r.at("metrics").get<std::string>()});
  }
  for (int p = 0; p < parts; ++p)
    if (!seen[p]) throw ConfigError("--merge", "part " + std::to_string(p) + " of " + std::to_string(parts) + " is missing");
  std::stable_sort(entries.begin(), entries.end(), [](const Entry& a, const Entry& b) {
    return a.variant != b.variant ? a.variant < b.variant : a.scene < b.scene;
  });
  for (const Entry& e : entries) summary.runs.push_back(MetricsFromJson(ReadFileText(e.path), e.path));
  std::filesystem::create_directories(out_dir);
  Summarise(out_dir, &summary);
  return summary;
}

}  // namespace cogdrive::sim
