// apps/cogdrive/commands.h — the subcommands of `cogdrive`, callable as functions.
// Each returns the process exit status: 0 success, 1 error (message on stderr),
// 3 finished but some input was skipped (named on stderr). Each binds its options to one or
// a few library calls; the flags are bound in cli.h.
#pragma once

#include <functional>
#include <iosfwd>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cogdrive/generate/generator.h"
#include "cogdrive/eval/evaluate.h"
#include "cogdrive/core/interaction_mode.h"
#include "cogdrive/io/dataset.h"
#include "cogdrive/predict/parked.h"
#include "cogdrive/predict/route_completion.h"
#include "cogdrive/predict/predictor.h"
#include "cogdrive/sim/batch.h"
#include "cogdrive/sim/closed_loop.h"
#include "cogdrive/sim/metrics.h"
#include "cogdrive/sim/render.h"

namespace cogdrive::app {

constexpr int kExitOk = 0;
constexpr int kExitError = 1;
constexpr int kExitSkipped = 3;

struct InspectOptions {
  std::string path;
  bool json = false;
  io::LoadOptions load;
};
int Inspect(const InspectOptions& options, std::ostream& out, std::ostream& err);

struct RenderOptions {
  std::string path;
  std::string out_png;
  int step = -1;             // -1 = last observed
  int scene_index = 0;       // which scene of a multi-scene source (INTERACTION cases)
  std::string scenario_id;   // alternatively, pick the scene by id
  bool future = false;
  double half_width_m = 0.0;
  io::LoadOptions load;
};
int Render(const RenderOptions& options, std::ostream& out, std::ostream& err);

// What `make demo` runs: closed-loop simulation on built-in generated interactive scenes
// (SUMO, one per layout, fixed seed; generated into OUT/scenes once and reused), comparing
// the planner variants as `cogdrive sim --compare` does, then the four real Argoverse 2
// scenes (ego AV from 4.0 s at the target speeds of ../shared/docs/DATA.md) when the shared
// data is there; metrics tables printed, pictures (snapshots PNG + GIF) in OUT.
struct DemoOptions {
  std::string data_dir;  // default: the shared data folder the build was configured with
  std::string out_dir = "out/demo";
  int num_scenes = 8;    // generated scenes (one per layout)
};
int Demo(const DemoOptions& options, std::ostream& out, std::ostream& err);

// Generates interactive scenes with SUMO into shards under run.out_dir and prints the
// summary and the histogram of interaction modes, layouts and rare behaviours to `out`;
// progress goes to `err`. With run.parts > 1 runs one part (generate::GeneratePart) and
// prints its summary; with `merge`, merges those part folders into run.out_dir
// (generate::MergeParts; the run's options come from the parts).
struct GenerateCommandOptions {
  generate::GenerateOptions run;
  std::vector<std::string> merge;  // --merge DIR...: part folders
};
int Generate(const GenerateCommandOptions& options, std::ostream& out, std::ostream& err);

// Scores forecasts on every scene under `data` (cogdrive/eval/evaluate.h) and prints the
// metrics (a table, or one JSON object with `json`) to `out`; progress goes to `err`.
// Exactly one of predictor / predictions / model names the forecasts.
struct EvalCommandOptions {
  std::string data;              // scenario file or folder
  std::string predictor;         // --predictor NAME (predict::MakePredictor)
  std::string predictions;       // --predictions FILE: .parquet a submission (eval/submission.h), else JSON (eval/predictions.h)
  std::string model;             // --model CKPT (predict::MakePredictor of a PredictorSpec)
  std::string device = "cpu";    // --model: its device and CPU threads per forward pass
  int threads = 2;
  predict::RouteCompletionOptions routes;  // --route-modes / --route-threshold (route_completion.h)
  predict::ParkedOptions parked;  // --keep-parked (parked.h): the predictor's forecasts with parked cars kept parked
  std::string save_predictions;  // --save-predictions FILE: what was scored, atomically (format by extension, eval::SavePredictions)
  std::string per_scene;         // --per-scene FILE: each scene's metrics as JSON lines, atomically
  std::string plot_dir;          // --plot DIR: calibration.png (reliability diagram, coverage)
  std::string part_file;         // --part-file FILE: this part's results (eval.part of eval.parts)
  std::vector<std::string> merge;  // --merge FILE...: the report of these part files
  bool json = false;
  bool progress = true;
  eval::EvalOptions eval;
  io::LoadOptions load;
};
int Eval(const EvalCommandOptions& options, std::ostream& out, std::ostream& err);

// `cogdrive predict SCENE --model CKPT --out PNG`: the scene at its last observed step with the
// K joint futures of every agent drawn (darker / more opaque = more probable) and the
// interaction mode of each of the focal's labelled neighbours written next to it: the mode
// realised by the most probable joint future (computed as the labels are,
// core/interaction_mode.h), and the ground-truth mode when the scene has a future.
struct PredictCommandOptions {
  std::string path;
  std::string out_png;
  int scene_index = 0;      // which scene of a multi-scene source
  std::string scenario_id;  // alternatively, pick the scene by id
  double half_width_m = 0.0;
  // The planning ego the forecast is conditioned on; empty: the scene's ego track (AV2 "AV")
  // when it is valid at the current step, else the focal.
  std::string ego_id;
  // --model CKPT; empty: the shipped model whose timing fits the scene (DefaultModelPathFor).
  std::string model;
  InteractionModeOptions interaction;  // neighbours and threshold of the labels
  io::LoadOptions load;
  std::string device = "cpu";  // the model's device and CPU threads per forward pass
  int threads = 2;
};
int Predict(const PredictCommandOptions& options, std::ostream& out, std::ostream& err);

// `cogdrive plan SCENE --t STEP`: one planning cycle at observed step STEP. The ego (the
// scene's ego track, AV2 "AV", or --ego) follows a lane route of the map; the other agents
// within ~60 m are forecast by the predictor; the trajectory tree is planned, its Summary
// printed (with --json: one JSON object) and, with --out, drawn over the forecasts.
// Exit 0 when the planner ran (a plan, or a fallback: its status is printed), 3 when the scene
// has no planning problem (the ego off every lane, no corridor), 1 on bad input or options.
struct PlanCommandOptions {
  std::string path;
  int step = 49;                  // observed step planned from (AV2: 49 = last observed)
  std::string ego_id;             // empty: the scene's ego track
  // --predictor NAME; both empty: the shipped model (DefaultModelPath) when present and the
  // build has model support, else lane-following.
  std::string predictor;
  std::string model;              // --model CKPT
  predict::RouteCompletionOptions routes;  // --route-modes / --route-threshold (route_completion.h)
  bool keep_parked = true;  // --keep-parked / --no-keep-parked (sim::PlanAtStep; predict/parked.h)
  std::string out_png;            // empty: no picture
  bool json = false;
  std::string config;             // --config: a JSON file's "planner" section (sim/batch.h)
  double target_speed_mps = -1.0; // < 0: automatic (planner::TargetSpeed)
  double half_width_m = 0.0;      // view half-width; 0 = fit the plan and nearby agents
  io::LoadOptions load;
};
int Plan(const PlanCommandOptions& options, std::ostream& out, std::ostream& err);

// `cogdrive sim SCENE...`: closed-loop log-replay runs (cogdrive/sim/closed_loop.h) of every
// scene under the given paths, for every variant (predictor x planner), with metrics
// (cogdrive/sim/metrics.h) printed per run and aggregated as a table.
// Output folder: OUT/config.json (the resolved options), OUT/summary.json (aggregate + runs),
// OUT/summary.csv (one row per run), and per run OUT/<scenario>/<predictor>+<planner>/
// metrics.json, snapshots.png and run.gif (pictures for the first `pictures` scenes); with
// reactive agents the run folder is <predictor>+<planner>+<agents>.
// Exit 0; 3 when a scene could not be simulated (named on stderr) or read.
struct SimCommandOptions {
  // Scenes, per-run options, outputs, pictures, resume, parts: the batch library's own
  // options (cogdrive/sim/batch.h); Sim() adds the variants, the target speeds and streams.
  sim::BatchOptions batch;
  // "V" for every scene, or "PREFIX=V,PREFIX=V,..." by scenario-id prefix ("*=V": the rest).
  std::string target_speed;
  std::string route_source = "log";     // "log" | "map" (sim::RouteSource)
  std::string agents = "log";           // "log" | "idm" | "sumo" (sim::AgentPolicy)
  std::vector<std::string> predictors;  // built-in names; empty: the model when there is one,
                                        // else lane-following
  std::string model;                    // --model CKPT (default: the shipped model if present)
  // --route-modes / --route-threshold: the model's modes completed with the map's routes
  // (route_completion.h); the baselines of --compare stay as they are.
  predict::RouteCompletionOptions routes;
  std::vector<std::string> planners;    // "tree" | "single-mode"; empty: tree
  bool compare = false;   // the three standard variants (tree+model, tree+lane-following,
                          // single-mode+model; without a model: tree+lane-following,
                          // single-mode+lane-following, tree+constant-velocity)
  bool progress = true;
  // Instead of simulating, combine these part folders (written with batch.parts > 1) into
  // batch.out_dir's summary.json, summary.csv and table, as one run over every scene writes them.
  std::vector<std::string> merge;
};
int Sim(const SimCommandOptions& options, std::ostream& out, std::ostream& err);

// The shipped checkpoint (models/cogdrive.pt in the source tree) when it exists, else "".
std::string DefaultModelPath();
// The learned model in the closed loop (plan, sim, demo): each forward pass in 2 row blocks
// on the CPU (the calling thread and one inter-op worker; model_predictor.h).
predict::PredictorSpec ClosedLoopModel(const std::string& checkpoint);
// The shipped checkpoint whose timing fits a scene observed for `observed_steps` steps: the
// INTERACTION-timed models/cogdrive_interaction.pt (10 observed steps) when the scene has
// fewer than the AV2 model's 50 and that file exists, else DefaultModelPath().
std::string DefaultModelPathFor(int observed_steps);

// The scene of `path` with id `scenario_id`, else the `scene_index`-th (io::FindScene), with
// the load problems and, when there is no such scene, why written to `err`; *skipped tells
// whether a bad source was skipped.
std::optional<Scenario> SelectScene(const std::string& path, const io::LoadOptions& load, int scene_index,
                                    const std::string& scenario_id, std::ostream& err, bool* skipped);

}  // namespace cogdrive::app
