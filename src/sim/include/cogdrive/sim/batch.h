// cogdrive/sim/batch.h — closed-loop runs over a set of scenes and variants (what `cogdrive
// sim` does), as a library: load, run every variant on every scene, write each run's
// metrics.json (and pictures), resume, aggregate, and split / merge across machines.
//
// Output layout: OUT/<scenario>/<predictor>+<planner>[+<agents>]/metrics.json (+ snapshots.png,
// run.gif for the first `pictures` scenes), OUT/summary.json, OUT/summary.csv; a part run
// (parts > 1) also writes OUT/part.json: its part, the resolved config and, per run, the
// variant index, the scene's index in the load order and the metrics path. MergeBatch reads
// the part folders and writes the summary one run over every scene writes (runs in the same
// order: variant-major, scenes in load order), since a run does not depend on what ran
// before it in the process.
#pragma once

#include <functional>
#include <ostream>
#include <string>
#include <vector>

#include "cogdrive/io/dataset.h"
#include "cogdrive/predict/predictor.h"
#include "cogdrive/sim/closed_loop.h"
#include "cogdrive/sim/metrics.h"
#include "cogdrive/sim/render.h"

namespace cogdrive::sim {

struct BatchVariant {
  predict::Predictor* predictor = nullptr;  // not owned; used for every scene of the variant
  PlannerVariant planner = PlannerVariant::kTree;
};

struct BatchOptions {
  std::vector<std::string> paths;         // scenario files or folders (io::ForEachScene)
  io::LoadOptions load;
  std::vector<std::string> scenario_ids;  // only these (empty: all)
  int max_scenes = 0;                     // 0: all
  SimOptions sim;                         // every run's options (variant and target speed set per run)
  // The desired speed of a scene (m/s; < 0: the logged speed clamped, SimOptions' rule).
  std::function<double(const std::string& scenario_id)> target_speed;
  std::string out_dir = "out/sim";
  int pictures = 8;                       // snapshots + GIF for the first N scenes of each variant
  RunPictureOptions picture;
  bool resume = false;                    // reuse runs whose metrics.json exists
  int part = 0, parts = 1;                // this invocation runs scenes with index % parts == part
  std::string config_json;                // the resolved configuration (written to part.json)
  std::ostream* lines = nullptr;          // one MetricsLine per run
  std::ostream* progress = nullptr;       // "[done/total] runs/s ETA"
  std::ostream* problems = nullptr;       // skipped sources and scenes
  bool IsValid(std::string* why) const;
};

struct BatchSummary {
  std::vector<RunMetrics> runs;  // variant-major, scenes in load order
  size_t num_variants = 0;
  bool skipped = false;          // a source or a scene was skipped (each reported)
  std::string table;             // the aggregate table (+ the rare-behaviour one)
};

// Throws ConfigError on bad options, Error when no scene is found.
BatchSummary RunBatch(const BatchOptions& options, const std::vector<BatchVariant>& variants);

// The summary of one split run from its part folders (any order) into out_dir. Throws
// InputError / ConfigError naming the folder: a part missing or twice, another run's part
// (its config differs), a folder without part.json.
BatchSummary MergeBatch(const std::vector<std::string>& part_dirs, const std::string& out_dir);

// Config files (`cogdrive sim --config`, `cogdrive plan --config`): one JSON object with
//   "planner": PlannerOptions by its field list (planner.h ForEachField), nested
//              ({"weights": {"speed": 2.0}}) or dotted ({"weights.speed": 2.0});
//              "backend" is "tree" or "ipopt";
//   "idm":     IdmOptions by name;
//   at the top level start_s, duration_s and "scene": the scene adapter's options
//   (planner::ScenarioProblemOptions: lane_search_radius_m, route_length_m, ...).
// Only what the file names changes. The "planner" and "idm" sections of a run's resolved
// config.json (BatchConfigJson) are such sections. Throws InputError naming the file when it
// does not parse, ConfigError naming the file and the key on an unknown key, a value of the
// wrong type, or options that fail IsValid.
void ApplyConfigFile(const std::string& path, SimOptions* options);
// The same from JSON text; `origin` names it in errors (e.g. "simulate(config=...)").
void ApplyConfigText(const std::string& json_text, const std::string& origin, SimOptions* options);
// Only the "planner" section (and nothing else may be in the file).
void ApplyPlannerConfigFile(const std::string& path, planner::PlannerOptions* options);

// The desired speed of scene `scenario_id` (m/s) from a spec "V" (every scene) or
// "PREFIX=V,PREFIX=V,...,*=V" (the first entry whose prefix starts the id; "*": the rest);
// -1 (auto: BatchOptions::target_speed's rule) for an empty spec or when no entry matches.
// Throws ConfigError("--target-speed", ...) on a malformed spec or a speed < 0 or not finite.
double TargetSpeedFor(const std::string& spec, const std::string& scenario_id);

// A variant by name, as the resolved configuration records it.
struct NamedVariant {
  std::string predictor;  // a predictor's name, or a model checkpoint's path
  PlannerVariant planner = PlannerVariant::kTree;
};

// The variants `cogdrive sim` runs. With `compare` the three standard ones: main + tree,
// the baseline + tree, main + single-mode, where the baseline is lane-following, or
// constant-velocity when main is lane-following itself. Else every predictor x planner
// ("tree" | "single-mode"), where no predictors means {main} and no planners {"tree"}.
// Throws ConfigError("--planner", ...) on an unknown planner.
std::vector<NamedVariant> SelectVariants(bool compare, const std::string& main_predictor,
                                         const std::vector<std::string>& predictors,
                                         const std::vector<std::string>& planners);

// The resolved configuration of a batch as `cogdrive sim` writes it to OUT/config.json
// (pretty-printed, ends with a newline): the scenes, the run options (units in the names),
// the variants, the planner and plant limits and the ego's geometry. `target_speed`,
// `route_source` and `agents` are recorded as given on the command line (an empty
// target_speed: auto).
std::string BatchConfigJson(const BatchOptions& batch, const std::vector<NamedVariant>& variants,
                            const std::string& target_speed, const std::string& route_source,
                            const std::string& agents);

}  // namespace cogdrive::sim
