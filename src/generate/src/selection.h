// selection.h (private to cogdrive::generate) — the in-order scene selection that the unsplit
// run (Generate) and the merge of a split run (MergeParts) share, and the run's option field
// list (generate_config.json, part folders).
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cogdrive/generate/generator.h"

namespace cogdrive::generate {

// What the selection reads of task k: its candidate scenes in RunTask's order and its stats.
struct TaskCandidates {
  std::vector<Scenario> scenes;
  TaskStats stats;
};

// Where the selection gets the tasks from: the thread pool of Generate, or the part folders of
// MergeParts.
class TaskSource {
 public:
  virtual ~TaskSource() = default;
  // Task k's candidates. Asked in increasing k, only for tasks whose layout still needs scenes
  // and k < MaxTasks. Throws (a failed simulation, a task the parts did not run).
  virtual TaskCandidates Get(int task_index) = 0;
  // The quota of layout slot `slot` (an index into options.layouts) is filled: none of its
  // later tasks will be asked for.
  virtual void LayoutFilled(int /*slot*/) {}
};

// THE selection (generator.h, Quotas): for k = 0, 1, ... takes the scenes of task k that its
// layout still needs (at most the per-task cap, evenly spread), relaxing a layout's quota
// after 3 tasks in a row that give it nothing, until options.num_scenes are chosen; writes the
// shards, the INTERACTION export and generate_config.json to options.out_dir. Throws Error
// when MaxTasks tasks do not give enough scenes; on any throw, the shards and export files it
// Scenes one task may give: max_scenes_per_task, at most ceil(num_scenes / layouts).
int PerTaskCap(const GenerateOptions& options);
// The worker threads of a run: num_threads, or the machine's cores when 0.
int WorkerThreads(const GenerateOptions& options);

// wrote are removed again.
GenerateSummary SelectInTaskOrder(const GenerateOptions& options, TaskSource& source, std::ostream* progress);

// Throws Error when sumo or netconvert is not on PATH.
void CheckTools(const GenerateOptions& options);

// The source_path RunTask gives a scene (shards store it, but their reader replaces it with
// the shard location: part folders restore it so the merged shards carry the same bytes).
inline std::string GeneratedSourcePath(const Scenario& scene) { return scene.id; }

// The options that decide what a run makes (GenerateOptions, "Not part of a run's identity"),
// as generate_config.json lists them (without the histogram). One field list writes, reads
// and compares them.
nlohmann::ordered_json RunConfigJson(const GenerateOptions& options);
// Sets the fields of RunConfigJson from `run` (read from `file`, under the key `key`);
// throws InputError naming the file and the field ("run.seed: expected an unsigned integer").
void ReadRunConfig(const nlohmann::json& run, const std::string& file, const std::string& key, GenerateOptions* options);

}  // namespace cogdrive::generate
