#include "selection.h"

#include <thread>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <type_traits>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <thread>
#include <ostream>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"
#include "cogdrive/io/interaction_export.h"
#include "cogdrive/io/shard.h"

namespace cogdrive::generate {

namespace fs = std::filesystem;

namespace {

// ---- the run's field list ------------------------------------------------------------------

// Every option that decides what a run makes, in generate_config.json's order (JSON pointers:
// "/interaction/threshold_rad" is a member of the object "interaction"). The visitor gets
// Number (int, uint64_t, double), Layouts, TimingName, ExportName (export_interaction <-> "interaction"
// or "") and Derived (written for readers of the file, not read back).
template <class Options, class Visitor>
void ForEachRunField(Options& o, Visitor& v) {
  v.Number("/num_scenes", o.num_scenes);
  v.Number("/seed", o.seed);
  v.Layouts("/layouts", o.layouts);
  v.TimingName("/timing", o.timing);
  v.Derived("/num_observed", o.num_observed());
  v.Derived("/num_future", o.num_future());
  v.Number("/rare_share", o.rare_share);
  v.Number("/collision_share", o.collision_share);
  v.ExportName("/export", o.export_interaction);
  v.Number("/interaction/threshold_rad", o.interaction.threshold_rad);
  v.Number("/interaction/num_neighbors", o.interaction.num_neighbors);
  v.Number("/interaction/max_neighbor_distance_m", o.interaction.max_neighbor_distance_m);  // null: infinity
  v.Number("/sim_duration_s", o.sim_duration_s);
  v.Number("/warmup_s", o.warmup_s);
  v.Number("/window_stride_s", o.window_stride_s);
  v.Number("/scenes_per_window", o.scenes_per_window);
  v.Number("/max_scenes_per_task", o.max_scenes_per_task);
  v.Number("/conflict_radius_m", o.conflict_radius_m);
  v.Number("/max_conflict_time_gap_s", o.max_conflict_time_gap_s);
  v.Number("/overlap_margin_m", o.overlap_margin_m);
  v.Number("/scenes_per_shard", o.scenes_per_shard);
  auto& p = o.population;  // rare_driver_share, ignore_right_of_way_share: set by RunTask
  v.Number("/population/speed_factor_mean", p.speed_factor_mean);
  v.Number("/population/speed_factor_sd", p.speed_factor_sd);
  v.Number("/population/sigma_lo", p.sigma_lo);
  v.Number("/population/sigma_hi", p.sigma_hi);
  v.Number("/population/tau_lo", p.tau_lo);
  v.Number("/population/tau_hi", p.tau_hi);
  v.Number("/population/min_gap_lo", p.min_gap_lo);
  v.Number("/population/min_gap_hi", p.min_gap_hi);
  v.Number("/population/accel_lo", p.accel_lo);
  v.Number("/population/accel_hi", p.accel_hi);
  v.Number("/population/decel_lo", p.decel_lo);
  v.Number("/population/decel_hi", p.decel_hi);
  v.Number("/population/impatience_lo", p.impatience_lo);
  v.Number("/population/impatience_hi", p.impatience_hi);
  v.Number("/population/jm_sigma_minor_lo", p.jm_sigma_minor_lo);
  v.Number("/population/jm_sigma_minor_hi", p.jm_sigma_minor_hi);
  v.Number("/population/lc_assertive_lo", p.lc_assertive_lo);
  v.Number("/population/lc_assertive_hi", p.lc_assertive_hi);
  v.Number("/population/bicycle_share", p.bicycle_share);
  v.Number("/population/ped_speed_factor_mean", p.ped_speed_factor_mean);
  v.Number("/population/ped_speed_factor_sd", p.ped_speed_factor_sd);
  // Optional: runs written before realism existed had none (read as all zero).
  auto& r = o.realism;
  v.Optional("/realism/position_noise_m", r.position_noise_m);
  v.Optional("/realism/noise_correlation", r.noise_correlation);
  v.Optional("/realism/late_start_share", r.late_start_share);
  v.Optional("/realism/gap_share", r.gap_share);
  v.Optional("/realism/parked_vehicles", r.parked_vehicles);
  v.Optional("/realism/lateral_offset_m", r.lateral_offset_m);
  v.Optional("/realism/lateral_correlation", r.lateral_correlation);
}

using Pointer = nlohmann::ordered_json::json_pointer;

struct RunWriter {
  nlohmann::ordered_json out = nlohmann::ordered_json::object();
  template <class T>
  void Number(const char* name, const T& value) {
    if constexpr (std::is_floating_point_v<T>)
      if (std::isinf(value) && value > 0) {  // JSON has no infinity
        out[Pointer(name)] = nullptr;
        return;
      }
    out[Pointer(name)] = value;
  }
  void Layouts(const char* name, const std::vector<LayoutKind>& layouts) {
    auto& list = out[Pointer(name)] = nlohmann::ordered_json::array();
    for (LayoutKind l : layouts) list.push_back(ToString(l));
  }
  void TimingName(const char* name, Timing t) { out[Pointer(name)] = t == Timing::kAv2 ? "av2" : "interaction"; }
  void ExportName(const char* name, bool on) { out[Pointer(name)] = on ? "interaction" : ""; }
  void Derived(const char* name, int value) { out[Pointer(name)] = value; }
  template <class T>
  void Optional(const char* name, const T& value) { Number(name, value); }
};

struct RunReader {
  const nlohmann::json& run;
  const std::string& file;
  const std::string& key;

  std::string Field(const char* name) const {
    std::string dotted = key + name;
    std::replace(dotted.begin(), dotted.end(), '/', '.');
    return dotted;
  }
  const nlohmann::json& At(const char* name) const {
    const nlohmann::json::json_pointer ptr(name);
    if (!run.contains(ptr)) throw InputError(file, Field(name), "missing");
    return run.at(ptr);
  }
  void Number(const char* name, int& value) const {
    const auto& j = At(name);
    if (!j.is_number_integer()) throw InputError(file, Field(name), "expected an integer");
    value = j.get<int>();
  }
  void Number(const char* name, uint64_t& value) const {
    const auto& j = At(name);
    if (!j.is_number_unsigned()) throw InputError(file, Field(name), "expected an unsigned integer");
    value = j.get<uint64_t>();
  }
  void Number(const char* name, double& value) const {
    const auto& j = At(name);
    if (!j.is_number() && !j.is_null()) throw InputError(file, Field(name), "expected a number (null: infinity)");
    value = j.is_null() ? std::numeric_limits<double>::infinity() : j.get<double>();
  }
  void Layouts(const char* name, std::vector<LayoutKind>& layouts) const {
    const auto& j = At(name);
    if (!j.is_array()) throw InputError(file, Field(name), "expected a list of layout names");
    layouts.clear();
    for (const auto& e : j) {
      const auto kind = e.is_string() ? ParseLayoutKind(e.get<std::string>()) : std::nullopt;
      if (!kind) throw InputError(file, Field(name), "unknown layout " + e.dump());
      layouts.push_back(*kind);
    }
  }
  void TimingName(const char* name, Timing& t) const {
    const auto& j = At(name);
    if (j != "av2" && j != "interaction") throw InputError(file, Field(name), "expected \"av2\" or \"interaction\"");
    t = j == "av2" ? Timing::kAv2 : Timing::kInteraction;
  }
  void ExportName(const char* name, bool& on) const {
    const auto& j = At(name);
    if (j != "interaction" && j != "") throw InputError(file, Field(name), "expected \"interaction\" or \"\"");
    on = j == "interaction";
  }
  void Derived(const char*, int) const {}
  template <class T>
  void Optional(const char* name, T& value) const {
    if (run.contains(nlohmann::json::json_pointer(name))) Number(name, value);
  }
};

// ---- the selection's state -----------------------------------------------------------------

// Per layout slot: the quota, the scenes taken so far, and whether the quota is relaxed (after
// kStarvedTasks tasks in a row that gave nothing: any kind then fills its remaining slots).
class Quotas {
 public:
  static constexpr int kStarvedTasks = 3;

  explicit Quotas(const GenerateOptions& o)
      : quota_(LayoutQuotas(o)), taken_(quota_.size()), relaxed_(quota_.size(), 0), starved_(quota_.size(), 0),
        cap_(PerTaskCap(o)) {}

  int size() const { return static_cast<int>(quota_.size()); }
  bool Full(int slot) const { return taken_[slot].Total() >= quota_[slot].Total(); }
  int CollisionsRequested() const {
    int n = 0;
    for (const SceneCounts& q : quota_) n += q.collision;
    return n;
  }

  // How many of each kind to take from a task of `slot` that offers `have`: what the layout
  // still needs, within the per-task cap; a relaxed layout fills the rest of its budget with
  // whatever is left (rare first, then normal, then collisions). Records the take.
  SceneCounts Take(int slot, const SceneCounts& have) {
    const SceneCounts& q = quota_[slot];
    SceneCounts& t = taken_[slot];
    SceneCounts take;
    int budget = std::min(cap_, q.Total() - t.Total());
    take.collision = std::min({have.collision, std::max(0, q.collision - t.collision), budget});
    budget -= take.collision;
    take.rare = std::min({have.rare, std::max(0, q.rare - t.rare), budget});
    budget -= take.rare;
    take.normal = std::min({have.normal, std::max(0, q.normal - t.normal), budget});
    budget -= take.normal;
    if (relaxed_[slot])
      for (auto [kind, available] :
           {std::pair{&take.rare, have.rare}, {&take.normal, have.normal}, {&take.collision, have.collision}}) {
        const int extra = std::min(available - *kind, budget);
        *kind += extra;
        budget -= extra;
      }
    t.collision += take.collision;
    t.rare += take.rare;
    t.normal += take.normal;
    if (take.Total() > 0)
      starved_[slot] = 0;
    else if (++starved_[slot] >= kStarvedTasks)
      relaxed_[slot] = 1;
    return take;
  }

  // "roundabout 3/12, t_rbl 0/12": the layouts still short of their quota.
  std::string ShortOf(const GenerateOptions& o) const {
    std::string s;
    for (int i = 0; i < size(); ++i)
      if (!Full(i))
        s += std::string(s.empty() ? "" : ", ") + ToString(o.layouts[i]) + " " + std::to_string(taken_[i].Total()) +
             "/" + std::to_string(quota_[i].Total());
    return s;
  }

 private:
  std::vector<SceneCounts> quota_, taken_;
  std::vector<int> relaxed_, starved_;
  int cap_;
};

// The run's output folder: shards of scenes_per_shard scenes, and the INTERACTION export.
// Destroyed before Finish (a task failed, the parts ran too few tasks), it removes what it
// wrote: a folder never holds part of a result.
class SceneOutput {
 public:
  explicit SceneOutput(const GenerateOptions& o) : o_(o) {}
  ~SceneOutput() {
    if (finished_) return;
    std::error_code ec;
    for (const std::string& path : written_) fs::remove(path, ec);
  }
  SceneOutput(const SceneOutput&) = delete;
  SceneOutput& operator=(const SceneOutput&) = delete;

  // The chosen scenes of task k (of layout slot `slot`), up to num_scenes in all.
  void AddTask(int task_index, int slot, const std::vector<Scenario>& chosen, GenerateSummary* summary) {
    if (o_.export_interaction && !chosen.empty()) {
      char name[160];
      std::snprintf(name, sizeof name, "SUMO_%s_s%llu_t%05d", ToString(o_.layouts[slot]),
                    static_cast<unsigned long long>(o_.seed), task_index);
      const std::string dir = o_.out_dir + "/interaction";
      written_.push_back(dir + "/maps/" + name + ".osm");
      written_.push_back(io::WriteInteractionScenario(dir, name, chosen, io::InteractionExportOptions{}));
      ++summary->exported_maps;
    }
    for (const Scenario& scene : chosen) {
      if (summary->num_scenes >= o_.num_scenes) break;
      if (!writer_) writer_ = std::make_unique<io::ShardWriter>(ShardPath(summary));
      writer_->Add(scene);
      AddToSummary(scene, summary);
      if (writer_->num_scenes() == o_.scenes_per_shard) FinishShard(summary);
    }
  }
  void Finish(GenerateSummary* summary) {
    if (writer_) FinishShard(summary);
    finished_ = true;
  }

 private:
  std::string ShardPath(const GenerateSummary* summary) const {
    char name[64];
    std::snprintf(name, sizeof name, "/scenes-%05zu%s", summary->shard_paths.size(), io::kShardExtension);
    return o_.out_dir + name;
  }
  void FinishShard(GenerateSummary* summary) {
    writer_->Finish();
    summary->shard_paths.push_back(ShardPath(summary));
    written_.push_back(summary->shard_paths.back());
    writer_.reset();
  }

  const GenerateOptions& o_;
  std::unique_ptr<io::ShardWriter> writer_;
  std::vector<std::string> written_;
  bool finished_ = false;
};

// The resolved configuration beside the outputs: the run's options and the histogram, no
// timing (so reruns and merges compare equal).
void WriteConfig(const GenerateOptions& o, const GenerateSummary& summary) {
  nlohmann::ordered_json config = RunConfigJson(o);
  config["histogram"] = {{"modes", summary.modes}, {"layouts", summary.layouts}, {"rare", summary.rare},
                         {"collisions", summary.collisions}};
  WriteFileAtomic(o.out_dir + "/generate_config.json", config.dump(2) + "\n");
}

void ReportProgress(const GenerateOptions& o, const GenerateSummary& summary,
                    std::chrono::steady_clock::time_point t0, std::ostream& progress) {
  const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double rate = summary.num_scenes / std::max(el, 1e-9);
  char line[160];
  std::snprintf(line, sizeof line, "\rgenerate: %d/%d scenes, %d simulations, %.1f scenes/s, ETA %.0f s   ",
                summary.num_scenes, o.num_scenes, summary.num_tasks, rate,
                (o.num_scenes - summary.num_scenes) / std::max(rate, 1e-9));
  progress << line << std::flush;
}

}  // namespace

nlohmann::ordered_json RunConfigJson(const GenerateOptions& options) {
  RunWriter writer;
  ForEachRunField(options, writer);
  return std::move(writer.out);
}

void ReadRunConfig(const nlohmann::json& run, const std::string& file, const std::string& key, GenerateOptions* options) {
  RunReader reader{run, file, key};
  ForEachRunField(*options, reader);
}

int PerTaskCap(const GenerateOptions& o) {
  const int layouts = static_cast<int>(o.layouts.size());
  return std::min(o.max_scenes_per_task, (o.num_scenes + layouts - 1) / layouts);
}

int WorkerThreads(const GenerateOptions& o) {
  return o.num_threads > 0 ? o.num_threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

GenerateSummary SelectInTaskOrder(const GenerateOptions& o, TaskSource& source, std::ostream* progress) {
  const auto t0 = std::chrono::steady_clock::now();
  fs::create_directories(o.out_dir);
  Quotas quotas(o);
  SceneOutput output(o);
  GenerateSummary summary;
  summary.collisions_requested = quotas.CollisionsRequested();
  for (int slot = 0; slot < quotas.size(); ++slot)
    if (quotas.Full(slot)) source.LayoutFilled(slot);
  struct EndLine {  // the progress line ends, also when a task throws
    std::ostream* progress;
    ~EndLine() {
      if (progress) *progress << "\n";
    }
  } end_line{progress};
  const int max_tasks = MaxTasks(o);
  for (int k = 0; summary.num_scenes < o.num_scenes; ++k) {
    if (k == max_tasks)
      throw Error("generate: only " + std::to_string(summary.num_scenes) + " scenes after " + std::to_string(k) +
                  " tasks (short: " + quotas.ShortOf(o) + "); check the layouts and options");
    const int slot = k % quotas.size();
    if (quotas.Full(slot)) continue;  // not asked for (the pool does not simulate it)
    TaskCandidates task = source.Get(k);
    summary.tasks_spanned = k + 1;
    ++summary.num_tasks;
    summary.rejected_overlap_windows += task.stats.rejected_overlap;
    summary.unrequested_collision_windows += task.stats.collision_windows;
    const SceneCounts take = quotas.Take(slot, CountScenes(task.scenes));
    if (quotas.Full(slot)) source.LayoutFilled(slot);
    output.AddTask(k, slot, SelectScenes(std::move(task.scenes), take), &summary);
    if (progress) ReportProgress(o, summary, t0, *progress);
  }
  output.Finish(&summary);
  WriteConfig(o, summary);
  return summary;
}

}  // namespace cogdrive::generate
