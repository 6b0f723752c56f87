// Generation in parts: GeneratePart keeps every task's candidates in a part folder,
// MergeParts replays the one selection (selection.h) over them.
//
// A part folder holds, per task k of the part,
//   task-NNNNN.cdshard  its candidate scenes in RunTask's order (written first)
//   task-NNNNN.json     {run_hash, task, scenes, offered, stats} (written second: the task is
//                       finished once it exists)
// and, once every task of the part is finished, part.json {format, version, part, parts,
// part_tasks, run_hash, sumo_version, run, tasks, tasks_reused, offered}.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <ostream>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"
#include "cogdrive/core/hash.h"
#include "cogdrive/generate/generator.h"
#include "cogdrive/generate/sumo_run.h"
#include "cogdrive/io/shard.h"
#include "selection.h"

namespace cogdrive::generate {

NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE(TaskStats, windows, rejected_overlap, collision_windows, agents)
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE(SceneCounts, collision, rare, normal)

namespace {

namespace fs = std::filesystem;

constexpr const char* kPartFormat = "cogdrive generate part";
constexpr int kPartVersion = 1;

std::string TaskPath(const std::string& dir, int task_index, const char* extension) {
  char name[64];
  std::snprintf(name, sizeof name, "/task-%05d%s", task_index, extension);
  return dir + name;
}

std::string RunHash(const nlohmann::ordered_json& run) {
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(Fnv1a(run.dump())));
  return hex;
}

// "run.seed (2 here, 1 there)": the first field in which `here` differs from `there`.
std::string FirstDifference(const nlohmann::json& here, const nlohmann::json& there, const std::string& key) {
  const nlohmann::json patch = nlohmann::json::diff(there, here);
  if (patch.empty()) return key;
  const nlohmann::json::json_pointer ptr(patch[0].at("path").get<std::string>());
  std::string field = key + ptr.to_string();
  std::replace(field.begin(), field.end(), '/', '.');
  auto value = [&](const nlohmann::json& j) { return j.contains(ptr) ? j.at(ptr).dump() : std::string("absent"); };
  return field + " (" + value(here) + " here, " + value(there) + " there)";
}

// The first line of `sumo --version` ("Eclipse SUMO sumo Version 1.15.0"): parts simulated by
// different SUMO versions give different tasks.
std::string SumoVersion(const GenerateOptions& o) {
  const std::string log = o.out_dir + "/.sumo_version.log";
  RunProcess({{o.sumo_binary, "--version"}, log, {}});
  std::ifstream in(log);
  std::string line;
  std::getline(in, line);
  in.close();
  std::error_code ec;
  fs::remove(log, ec);
  return line;
}

nlohmann::json ReadJsonFile(const std::string& path, const std::string& what) {
  try {
    return nlohmann::json::parse(ReadFileText(path));
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, "", "not " + what + ": " + e.what());
  }
}

// A finished task of a part folder: its json, checked against the run.
struct TaskRecord {
  int scenes = 0;
  SceneCounts offered;
  TaskStats stats;
};
TaskRecord ReadTaskRecord(const std::string& path, int task_index, const std::string& run_hash) {
  const nlohmann::json j = ReadJsonFile(path, "a task file of `cogdrive generate --part`");
  TaskRecord r;
  try {
    if (j.at("run_hash") != run_hash)
      throw InputError(path, "run_hash", j.at("run_hash").dump() + ", not this run's \"" + run_hash +
                                             "\": the folder holds tasks of another run; use another folder");
    if (j.at("task") != task_index) throw InputError(path, "task", "expected " + std::to_string(task_index));
    r.scenes = j.at("scenes").get<int>();
    r.offered = j.at("offered").get<SceneCounts>();
    r.stats = j.at("stats").get<TaskStats>();
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, "", std::string("malformed task file: ") + e.what());
  }
  return r;
}

// Runs one task of a part and writes its two files.
TaskRecord RunAndStoreTask(const GenerateOptions& o, int k, const std::string& run_hash) {
  TaskRecord r;
  const std::vector<Scenario> scenes = RunTask(o, k, &r.stats);
  io::ShardWriter writer(TaskPath(o.out_dir, k, io::kShardExtension));
  for (const Scenario& s : scenes) writer.Add(s);
  writer.Finish();
  r.scenes = static_cast<int>(scenes.size());
  r.offered = CountScenes(scenes);
  nlohmann::ordered_json j;
  j["run_hash"] = run_hash;
  j["task"] = k;
  j["scenes"] = r.scenes;
  j["offered"] = nlohmann::json(r.offered);  // the macros above define json, not ordered_json
  j["stats"] = nlohmann::json(r.stats);
  WriteFileAtomic(TaskPath(o.out_dir, k, ".json"), j.dump(1) + "\n");
  return r;
}

// A rerun into a folder with a part.json: only the same part of the same run.
void CheckPartFolder(const std::string& path, const GenerateOptions& o, const nlohmann::ordered_json& run) {
  if (!fs::exists(path)) return;
  const nlohmann::json j = ReadJsonFile(path, "a part file of `cogdrive generate --part`");
  const std::string use_another = "; use another --out for a new run";
  if (!j.contains("run") || j.value("format", "") != kPartFormat)
    throw InputError(path, "format", "not a part file of `cogdrive generate --part`" + use_another);
  if (j["run"] != nlohmann::json(run))
    throw InputError(path, "run", "the folder holds a part of another run: " +
                                      FirstDifference(nlohmann::json(run), j["run"], "run") + use_another);
  if (j.value("part", -1) != o.part || j.value("parts", -1) != o.parts)
    throw InputError(path, "part", "the folder holds part " + j.value("part", nlohmann::json()).dump() + " of " +
                                       j.value("parts", nlohmann::json()).dump() + ", not " + std::to_string(o.part) +
                                       " of " + std::to_string(o.parts) + use_another);
}

// The tasks of the part folders, read in order k (MergeParts).
struct PartFolder {
  std::string dir, path;
  int part = 0, part_tasks = 0;
};

class PartFolderSource : public TaskSource {
 public:
  PartFolderSource(std::vector<PartFolder> parts, std::string run_hash)
      : parts_(std::move(parts)), run_hash_(std::move(run_hash)) {}

  TaskCandidates Get(int k) override {
    const int m = static_cast<int>(parts_.size());
    const PartFolder& p = parts_[static_cast<size_t>(k % m)];
    if (k >= p.part_tasks) throw Error(TooFewTasks(k));
    const TaskRecord r = ReadTaskRecord(TaskPath(p.dir, k, ".json"), k, run_hash_);
    TaskCandidates task;
    const std::string shard = TaskPath(p.dir, k, io::kShardExtension);
    task.scenes = io::ReadShard(shard);
    if (static_cast<int>(task.scenes.size()) != r.scenes)
      throw InputError(shard, "", std::to_string(task.scenes.size()) + " scenes, its task file says " +
                                      std::to_string(r.scenes));
    for (Scenario& s : task.scenes) s.source_path = GeneratedSourcePath(s);
    task.stats = r.stats;
    return task;
  }

 private:
  // "the parts ran tasks 0..59; the selection needs task 60 and more: rerun the parts with
  // --tasks 91 (their finished tasks are reused), then merge again"
  std::string TooFewTasks(int k) const {
    const int m = static_cast<int>(parts_.size());
    int first_missing = k, low = parts_[0].part_tasks, high = low;
    for (const PartFolder& p : parts_) {
      first_missing = std::min(first_missing, p.part_tasks + ((p.part - p.part_tasks) % m + m) % m);
      low = std::min(low, p.part_tasks);
      high = std::max(high, p.part_tasks);
    }
    std::string ran = "the parts ran tasks 0.." + std::to_string(first_missing - 1);
    if (low != high) {
      ran += " (--tasks";
      for (const PartFolder& p : parts_) ran += " " + std::to_string(p.part_tasks) + " in " + p.dir;
      ran += ")";
    }
    const int suggest = std::max(k + m, (3 * k + 1) / 2 + 1);
    return "generate --merge: " + ran + "; the selection needs task " + std::to_string(k) +
           " and more: rerun the parts with --tasks " + std::to_string(suggest) +
           " (their finished tasks are reused), then merge again";
  }

  std::vector<PartFolder> parts_;
  std::string run_hash_;
};

}  // namespace

int DefaultPartTasks(const GenerateOptions& o) {
  const int layouts = static_cast<int>(o.layouts.size());
  const int q = (o.num_scenes + layouts - 1) / layouts;
  const int cap = PerTaskCap(o);
  const double per_task = std::min<double>(cap, std::max(1.0, 0.2 * WindowsPerTask(o)));
  const int need = static_cast<int>(std::ceil(q / per_task));
  const long long tasks = static_cast<long long>(layouts) * (static_cast<int>(std::ceil(1.5 * need)) + 3);
  return static_cast<int>(std::min<long long>(tasks, MaxTasks(o)));
}

std::string GeneratePartSummary::BriefReport() const {
  std::ostringstream s;
  s << "part " << part << " of " << parts << ": " << tasks << " tasks of 0.." << part_tasks - 1 << " ("
    << tasks_reused << " reused), offering " << offered.Total() << " candidate scenes (" << offered.collision
    << " collision, " << offered.rare << " rare, " << offered.normal << " normal), "
    << static_cast<int>(seconds * 10) / 10.0 << " s; " << rejected_overlap_windows
    << " windows rejected for overlaps; wrote " << part_file;
  return s.str();
}

GeneratePartSummary GeneratePart(const GenerateOptions& options, std::ostream* progress) {
  std::string why;
  if (!options.IsValid(&why)) throw ConfigError("generate", why);
  CheckTools(options);
  const auto t0 = std::chrono::steady_clock::now();
  GenerateOptions o = options;
  o.part_tasks = std::min(options.part_tasks > 0 ? options.part_tasks : DefaultPartTasks(options), MaxTasks(options));
  const nlohmann::ordered_json run = RunConfigJson(o);
  const std::string run_hash = RunHash(run);
  const std::string part_file = o.out_dir + "/part.json";
  fs::create_directories(o.out_dir);
  CheckPartFolder(part_file, o, run);

  GeneratePartSummary summary;
  summary.part = o.part;
  summary.parts = o.parts;
  summary.part_tasks = o.part_tasks;
  summary.part_file = part_file;
  std::vector<int> to_run;
  std::mutex mutex;
  auto add = [&](const TaskRecord& r) {
    std::lock_guard<std::mutex> lock(mutex);
    ++summary.tasks;
    summary.offered.collision += r.offered.collision;
    summary.offered.rare += r.offered.rare;
    summary.offered.normal += r.offered.normal;
    summary.rejected_overlap_windows += r.stats.rejected_overlap;
    if (progress)
      *progress << "\rgenerate part " << o.part << " of " << o.parts << ": " << summary.tasks << " tasks ("
                << summary.tasks_reused << " reused), " << summary.offered.Total() << " candidate scenes   "
                << std::flush;
  };
  for (int k = o.part; k < o.part_tasks; k += o.parts) {
    const std::string json = TaskPath(o.out_dir, k, ".json");
    if (fs::exists(json) && fs::exists(TaskPath(o.out_dir, k, io::kShardExtension))) {
      ++summary.tasks_reused;
      add(ReadTaskRecord(json, k, run_hash));
    } else {
      to_run.push_back(k);
    }
  }

  // The remaining tasks on a pool of threads; the first failure stops the others.
  const int threads = std::min<int>(static_cast<int>(to_run.size()),
                                    WorkerThreads(o));
  std::atomic<size_t> next{0};
  std::atomic<bool> failed{false};
  std::exception_ptr error;
  std::vector<std::thread> pool;
  for (int i = 0; i < threads; ++i)
    pool.emplace_back([&] {
      while (!failed) {
        const size_t n = next++;
        if (n >= to_run.size()) return;
        try {
          add(RunAndStoreTask(o, to_run[n], run_hash));
        } catch (...) {
          std::lock_guard<std::mutex> lock(mutex);
          if (!failed.exchange(true)) error = std::current_exception();
        }
      }
    });
  for (auto& t : pool) t.join();
  if (progress) *progress << "\n";
  if (error) std::rethrow_exception(error);
  std::error_code ec;
  if (o.work_dir.empty() && !o.keep_work) fs::remove_all(o.out_dir + "/.work", ec);

  nlohmann::ordered_json part;
  part["format"] = kPartFormat;
  part["version"] = kPartVersion;
  part["part"] = o.part;
  part["parts"] = o.parts;
  part["part_tasks"] = o.part_tasks;
  part["run_hash"] = run_hash;
  part["sumo_version"] = SumoVersion(o);
  part["run"] = run;
  part["tasks"] = summary.tasks;
  part["tasks_reused"] = summary.tasks_reused;
  part["offered"] = nlohmann::json(summary.offered);
  WriteFileAtomic(part_file, part.dump(1) + "\n");
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return summary;
}

GenerateSummary MergeParts(const std::vector<std::string>& part_dirs, const std::string& out_dir,
                           std::ostream* progress) {
  const auto t0 = std::chrono::steady_clock::now();
  if (part_dirs.empty()) throw ConfigError("--merge", "give the part folders");
  std::vector<PartFolder> parts;
  std::vector<std::string> given;  // part folder by part index ("" = not given)
  nlohmann::json run0;
  std::string path0, sumo0, hash0;
  for (const std::string& dir : part_dirs) {
    PartFolder p{dir, dir + "/part.json"};
    const nlohmann::json j = ReadJsonFile(p.path, "a part file of `cogdrive generate --part`");
    if (j.value("format", "") != kPartFormat || j.value("version", 0) != kPartVersion)
      throw InputError(p.path, "format", std::string("expected \"") + kPartFormat + "\" version " +
                                             std::to_string(kPartVersion) + " (a finished `cogdrive generate --part`)");
    int parts_here = 0;
    try {
      p.part = j.at("part").get<int>();
      p.part_tasks = j.at("part_tasks").get<int>();
      parts_here = j.at("parts").get<int>();
      if (given.empty()) {
        given.assign(static_cast<size_t>(std::max(parts_here, 1)), "");
        run0 = j.at("run");
        path0 = p.path;
        sumo0 = j.at("sumo_version").get<std::string>();
        hash0 = j.at("run_hash").get<std::string>();
      }
      if (parts_here != static_cast<int>(given.size()))
        throw InputError(p.path, "parts", std::to_string(parts_here) + ", but " + path0 + " has " +
                                              std::to_string(given.size()) + ": not one split run");
      if (j.at("run") != run0)
        throw InputError(p.path, "run", "differs from " + path0 + "'s at " + FirstDifference(j.at("run"), run0, "run") +
                                            ": parts of different runs");
      if (j.at("sumo_version") != sumo0)
        throw InputError(p.path, "sumo_version", j.at("sumo_version").dump() + ", but " + path0 + " has \"" + sumo0 +
                                                     "\": tasks simulated by other SUMO versions differ");
    } catch (const nlohmann::json::exception& e) {
      throw InputError(p.path, "", std::string("malformed part file: ") + e.what());
    }
    if (p.part < 0 || p.part >= parts_here)
      throw InputError(p.path, "part", "out of range 0.." + std::to_string(parts_here - 1));
    if (!given[static_cast<size_t>(p.part)].empty())
      throw InputError(p.path, "part", "part " + std::to_string(p.part) + " given twice (also " +
                                           given[static_cast<size_t>(p.part)] + ")");
    given[static_cast<size_t>(p.part)] = dir;
    parts.push_back(p);
  }
  for (size_t i = 0; i < given.size(); ++i)
    if (given[i].empty())
      throw ConfigError("--merge", "part " + std::to_string(i) + " of " + std::to_string(given.size()) +
                                       " is missing (give the folders of parts 0.." +
                                       std::to_string(given.size() - 1) + ")");
  std::sort(parts.begin(), parts.end(), [](const PartFolder& a, const PartFolder& b) { return a.part < b.part; });

  GenerateOptions o;
  ReadRunConfig(run0, path0, "run", &o);
  o.out_dir = out_dir;
  std::string why;
  if (!o.IsValid(&why)) throw InputError(path0, "run", why);
  if (RunHash(RunConfigJson(o)) != hash0)
    throw InputError(path0, "run_hash", "does not match its run (written by another version of cogdrive?)");
  PartFolderSource source(std::move(parts), hash0);
  GenerateSummary summary = SelectInTaskOrder(o, source, progress);
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return summary;
}

}  // namespace cogdrive::generate
