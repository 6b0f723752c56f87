// cogdrive/generate/generator.h — interactive scenes from SUMO: road layouts, driver
// populations with rare behaviours, headless simulation, FCD import and scene cutting into
// the project's scene model, stored as shards (cogdrive/io/shard.h).
//
// Pipeline per task k (one layout instance, independent of every other task):
//   Rng(seed, k) -> BuildNetwork(layouts[k % L]) -> ReadSumoNet -> WriteDemand -> RunSumo
//   (0.1 s steps, FCD) -> ReadFcd -> CutScenes. Tasks run on a pool of worker threads; their
//   scenes are consumed strictly in task order, so the shards are byte-identical for a seed
//   whatever the thread timing or count.
//
// Scene cutting: windows of num_observed + num_future steps every window_stride_s after a
// warm-up. A focal candidate is a vehicle valid over the whole window that, in the future
// (from the last observed step on), meets another agent at a conflict: their future paths
// come within conflict_radius_m at times at most max_conflict_time_gap_s apart, while
// neither agent starts on the other's future path (so followers and leaders in one lane do
// not count; crossings, merges and cut-ins do). Pedestrians and cyclists are never focal but
// count as conflict partners. Per window a task offers up to scenes_per_window candidates
// whose conflict involves a rare-behaviour driver and as many without (RunTask).
// Interaction labels (cogdrive/core/interaction_mode.h) of the focal with its nearest
// neighbours are stored with the scene.
//
// Quotas (Generate, LayoutQuotas): every entry of `layouts` gets num_scenes / L scenes
// (+1 for the first num_scenes % L), of which round(rare_share * n) involve a rare behaviour
// and round(collision_share * n) a flagged collision, rounded cumulatively over the layouts
// so the totals are round(share * num_scenes) exactly: the rare share is within 0.5 / N
// of --rare-share when the simulations offer enough candidates. Each task takes at most
// min(max_scenes_per_task, ceil(num_scenes / L)) scenes, evenly spread over its windows.
// A layout whose tasks offer nothing it still needs for 3 tasks in a row has its quota
// relaxed: from then on any kind fills its remaining slots (the histogram reports the shares
// reached; collisions requested but not found are reported, not an error). Tasks of layouts
// whose quota is filled are not simulated.
//
// Pedestrians: junction layouts (4-way, T, signalised) get sidewalks, walking areas and
// crossings (netconvert guesses them) and person trips between arms; SUMO's <person> FCD
// samples become ObjectType::kPedestrian tracks (positions are the person's centre).
//
// Agent states: SUMO reports the front-bumper centre and a heading along the lane polyline;
// headings are smoothed over +-0.3 s (lane polylines have kinks), positions are moved to the
// box centre and smoothed over the same window (symmetric, shrinking at the track ends),
// velocities are central differences of the smoothed centre positions. A vehicle that
// leaves the simulation and comes back (a teleport) continues as a new track "<id>#<n>".
// Overlapping bounding boxes (boxes shrunk by overlap_margin_m) are a collision. A window
// with a collision that involves a rare-behaviour driver yields scenes tagged collision=1
// (rare = that driver's behaviour) when collision_share > 0, and is skipped otherwise; with
// collision_share > 0 a share of drivers ignores right of way fully (kIgnoreRightOfWay) to
// provoke them. Windows with other overlaps (SUMO junction artefacts) are rejected and
// counted. So scenes tagged collision=0 have no overlapping boxes.
//
// Export (export_interaction): each task's chosen scenes also go to OUT/interaction/ as an
// INTERACTION scenario "SUMO_<layout>_s<seed>_t<task>" (maps/*.osm + train/*_train.csv,
// cogdrive/io/interaction_export.h): one 40-frame case (1 s + 3 s) per scene around its
// present, so INTERACTION-timed scenes are written whole and AV2-timed ones keep their
// last 1 s of history and first 3 s of future.
//
// Scene tags: layout, rare (the involved rare behaviour or "none"), rare_agent, collision
// ("0"/"1"), seed, task, timing.
//
// Across machines (GeneratePart, MergeParts; docs/DISTRIBUTED.md): part I of M simulates the
// tasks k = I, I + M, ... below part_tasks and keeps every candidate scene of each task in
// its folder; the merge replays the selection above over the parts' tasks in order k. The
// unsplit run and the merge share one selection function (a loop over "task k's
// candidates"), so the merged folder holds the unsplit run's files byte for byte:
//
//   GenerateOptions o;  o.num_scenes = 2000;  o.seed = 1;  o.parts = 3;
//   o.part = 0;  o.out_dir = "p0";  GeneratePart(o);      // on machine 0 (1, 2 likewise)
//   MergeParts({"p0", "p1", "p2"}, "out");                // = Generate with out_dir "out"
//
// The merge refuses parts of different runs (naming the first option that differs), a part
// missing or given twice, and fails, naming the --tasks to rerun the parts with, when the
// selection needs a task the parts did not run; it never writes a different result.
#pragma once

#include <cstdint>
#include <functional>
#include <iosfwd>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "cogdrive/core/interaction_mode.h"
#include "cogdrive/core/scenario.h"
#include "cogdrive/generate/layouts.h"
#include "cogdrive/generate/realism.h"
#include "cogdrive/generate/sumo_run.h"

namespace cogdrive::generate {

enum class Timing { kAv2, kInteraction };  // 5 s + 6 s, or 1 s + 3 s, at 10 Hz

struct GenerateOptions {
  std::string out_dir;               // shards, resolved config and summary go here
  int num_scenes = 100;
  uint64_t seed = 1;
  std::vector<LayoutKind> layouts = AllLayoutKinds();  // used round-robin by task index
  Timing timing = Timing::kAv2;
  double rare_share = 0.1;           // wanted share of scenes involving a rare behaviour
  // Wanted share of scenes with a rare-behaviour collision (tagged collision=1); part of
  // rare_share. 0: no collision scenes (their windows are skipped).
  double collision_share = 0.0;
  // rare_driver_share is set to 1.5 * rare_share (capped at 1), ignore_right_of_way_share to
  // 0.05 + 2 * collision_share when collision_share > 0.
  DriverPopulation population;
  InteractionModeOptions interaction;
  RealismOptions realism;            // tracker noise, late starts, gaps, parked cars (realism.h); off

  double sim_duration_s = 90.0;      // simulated time per task, s
  double warmup_s = 15.0;            // no window starts before, s (traffic builds up)
  double window_stride_s = 2.0;      // between window starts, s
  int scenes_per_window = 2;         // focal agents picked per window
  // At most this many scenes per simulation (evenly spread over its windows), and at most
  // ceil(num_scenes / layouts): small runs still cover every layout.
  int max_scenes_per_task = 30;
  double conflict_radius_m = 2.0;    // paths closer than this meet
  double max_conflict_time_gap_s = 4.0;
  double overlap_margin_m = 0.2;     // boxes shrunk by this on every side before testing

  int scenes_per_shard = 1000;
  int num_threads = 0;               // 0: std::thread::hardware_concurrency()
  std::string sumo_binary = "sumo";
  std::string netconvert_binary = "netconvert";
  std::string work_dir;              // "" = OUT/.work; removed per task unless keep_work
  bool keep_work = false;
  bool progress = true;              // progress line on stderr
  bool export_interaction = false;   // also write OUT/interaction/ (INTERACTION format)

  // Generation in parts (GeneratePart): this is part `part` of `parts`, running the tasks
  // k = part, part + parts, ... below part_tasks into out_dir (the part folder).
  int part = 0;
  int parts = 1;
  int part_tasks = 0;                // 0: DefaultPartTasks(*this)

  // Not part of a run's identity (where and how fast it runs, not what it makes): out_dir,
  // num_threads, the binaries, work_dir, keep_work, progress, part, parts, part_tasks, and
  // population.rare_driver_share / ignore_right_of_way_share (set from the shares above).
  // Every other field is listed in generate_config.json and must match between parts.

  bool IsValid(std::string* why) const;
  int num_observed() const { return timing == Timing::kAv2 ? 50 : 10; }
  int num_future() const { return timing == Timing::kAv2 ? 60 : 30; }
};

struct TaskStats {
  int windows = 0;            // windows examined
  int rejected_overlap = 0;   // windows dropped for overlaps without a rare driver
  int collision_windows = 0;  // windows with a rare-driver collision, skipped (not requested)
  int agents = 0;
};

// The task's generator: Rng(SplitMix64(SplitMix64(seed) ^ task_index)).
Rng TaskRng(const GenerateOptions& options, int task_index);

// What task k simulates: its network and demand, drawn from `rng` (TaskRng, then used on by
// RunTask for its window picks) exactly as RunTask draws them, and SUMO's run options. The
// one place that decides a task's SUMO setup: RunTask runs it as a child process, and
// `cogdrive sim --agents sumo` (cogdrive/sim/sumo_agents.h) replays it in process to
// co-simulate a generated scene. Writes the network and demand files into work_dir; the run
// options name work_dir/fcd.xml and work_dir/sumo.log. Throws Error when netconvert fails.
struct TaskSimulation {
  LayoutKind layout = LayoutKind::kFourWayPriority;
  Network network;
  std::shared_ptr<const Map> map;  // the network as a Map (SUMO's network frame)
  std::vector<Agent> agents;       // in order of departure (vehicle and person ids, sizes, rare behaviour)
  SumoRunOptions sumo;
};
TaskSimulation PrepareTask(const GenerateOptions& options, int task_index, const std::string& work_dir, Rng& rng);

// The candidate scenes of one task in window order (deterministic in options and task
// index), tagged; Generate chooses among them. Throws Error when a SUMO tool is missing or
// fails. Exposed for tests.
std::vector<Scenario> RunTask(const GenerateOptions& options, int task_index, TaskStats* stats = nullptr);

// Scenes by kind: collision (tag collision=1), rare (rare != none, no collision), normal.
struct SceneCounts {
  int collision = 0, rare = 0, normal = 0;
  int Total() const { return collision + rare + normal; }
};
SceneCounts CountScenes(const std::vector<Scenario>& scenes);
// Up to take.<kind> scenes of each kind, evenly spread over the candidates of that kind, in
// candidate order.
std::vector<Scenario> SelectScenes(std::vector<Scenario> candidates, const SceneCounts& take);
// Scenes wanted per entry of options.layouts (see Quotas above).
std::vector<SceneCounts> LayoutQuotas(const GenerateOptions& options);

struct GenerateSummary {
  int num_scenes = 0;
  int num_tasks = 0;          // tasks whose candidates were examined (their layout needed scenes)
  // 1 + the index of the last task read: tasks 0..tasks_spanned-1 decide the output, so a
  // split run of the same options needs part_tasks >= tasks_spanned.
  int tasks_spanned = 0;
  int rejected_overlap_windows = 0;
  std::vector<std::string> shard_paths;
  std::map<std::string, int> layouts;   // scenes per layout
  std::map<std::string, int> modes;     // labels per mode (yield / neutral / aggressive)
  std::map<std::string, int> rare;      // scenes per rare behaviour ("none" included)
  int collisions = 0;                   // scenes tagged collision=1
  int collisions_requested = 0;         // round(collision_share * num_scenes)
  int unrequested_collision_windows = 0;  // skipped (collision_share = 0)
  int exported_maps = 0;                // INTERACTION scenarios written (export_interaction)
  double seconds = 0.0;                 // wall time: the only field that differs between reruns

  std::string BriefReport() const;      // one line
  std::string Histogram() const;        // multi-line table of modes, layouts, rare behaviours
};

// Runs the whole generation. Throws ConfigError on invalid options (parts > 1 included: that
// is GeneratePart), Error on tool failure. Writes out_dir/scenes-NNNNN.cdshard,
// out_dir/generate_config.json (the run's options and histogram, no timing) and, with
// export_interaction, out_dir/interaction/.
GenerateSummary Generate(const GenerateOptions& options, std::ostream* progress = nullptr);

// The most tasks a run examines before it stops with "only n scenes after ... tasks":
// 20 * num_scenes + 100.
int MaxTasks(const GenerateOptions& options);

// The windows RunTask examines per task: starts every window_stride_s from warmup_s while a
// whole scene fits in sim_duration_s.
int WindowsPerTask(const GenerateOptions& options);

// The task count a split run covers by default. A part cannot know when a layout's quota is
// filled (that depends on the other parts' tasks), so it runs every task of its share below
// the count, and the count must reach the last task the selection reads: L x the tasks the
// slowest layout needs. Per layout, q = ceil(num_scenes / L) scenes at s per task need
// ceil(q / s) tasks, s = min(cap, max(1, 0.2 x WindowsPerTask)) (cap: the per-task cap,
// min(max_scenes_per_task, q)); 0.2 scenes per window is what the poorest layout gave in the
// 2000-scene run of docs/GENERATE.md (250 scenes from its 37 tasks of 33 windows). Default:
// L x (ceil(1.5 x ceil(q / s)) + 3), at most MaxTasks. That run read tasks 0..292 (170
// simulated: the others' layouts were full); the default there is 480.
int DefaultPartTasks(const GenerateOptions& options);

struct GeneratePartSummary {
  int part = 0, parts = 1;
  int part_tasks = 0;         // tasks 0..part_tasks-1 are split among the parts
  int tasks = 0;              // this part's: k = part, part + parts, ... < part_tasks
  int tasks_reused = 0;       // found finished in the folder (a rerun): not simulated again
  SceneCounts offered;        // candidate scenes of its tasks, by kind (the merge chooses)
  int rejected_overlap_windows = 0;
  std::string part_file;      // out_dir/part.json
  double seconds = 0.0;

  std::string BriefReport() const;  // one line
};

// Runs part options.part of options.parts (tasks below part_tasks, or DefaultPartTasks; at
// most MaxTasks) into the part folder options.out_dir:
// task-NNNNN.cdshard (the task's candidate scenes in RunTask's order) and task-NNNNN.json
// (its TaskStats and counts), each written atomically, then part.json (the run's options,
// the SUMO version, part, parts, part_tasks). A rerun into the same folder reuses every
// finished task of the same run (a larger part_tasks adds the missing ones); a folder of
// another run is refused (InputError naming its part.json or task file). Throws as Generate.
GeneratePartSummary GeneratePart(const GenerateOptions& options, std::ostream* progress = nullptr);

// Replays the selection over the tasks of the part folders (parts 0..M-1, in any order) and
// writes out_dir as Generate writes it. Throws InputError naming the part file for parts of
// different runs (the first option that differs), of another part count, given twice or not
// finished; ConfigError for a part missing; Error when the selection needs a task the parts
// did not run ("... rerun the parts with --tasks T").
GenerateSummary MergeParts(const std::vector<std::string>& part_dirs, const std::string& out_dir,
                           std::ostream* progress = nullptr);

// Tallies of a set of scenes (as Generate prints them).
void AddToSummary(const Scenario& scene, GenerateSummary* summary);

}  // namespace cogdrive::generate
