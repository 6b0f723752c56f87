// The closed-loop commands: sim (a batch of runs, or the merge of its parts) and demo.
#include "commands.h"

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <map>
#include <ostream>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"
#include "cogdrive/sim/batch.h"

namespace cogdrive::app {

int Sim(const SimCommandOptions& options, std::ostream& out, std::ostream& err) {
  if (!options.merge.empty()) {
    if (!options.batch.paths.empty()) throw ConfigError("--merge", "merges part folders; give no scenes with it");
    const sim::BatchSummary merged = sim::MergeBatch(options.merge, options.batch.out_dir);
    out << "\n" << merged.table;
    out << "merged " << options.merge.size() << " parts (" << merged.runs.size() << " runs) into " << options.batch.out_dir
        << "/summary.json and summary.csv\n";
    return kExitOk;
  }
  if (options.batch.paths.empty()) throw ConfigError("SCENE", "give at least one scenario file or folder");
  if (!options.model.empty() && !options.predictors.empty() && !options.compare)
    throw ConfigError("--model", "give --model or --predictor, not both (or --compare)");
  sim::TargetSpeedFor(options.target_speed, "");  // malformed specs fail before any work
  std::string model = options.model;
  if (model.empty() && options.predictors.empty() && predict::CheckpointsSupported()) model = DefaultModelPath();  // none: lane-following

  // "model": the checkpoint `model`; the predictors, made once.
  const std::vector<sim::NamedVariant> variants = sim::SelectVariants(
      options.compare, model.empty() ? "lane-following" : "model", options.predictors, options.planners);
  std::map<std::string, std::unique_ptr<predict::Predictor>> predictors;
  std::vector<sim::BatchVariant> batch_variants;
  std::vector<sim::NamedVariant> named = variants;
  for (size_t i = 0; i < variants.size(); ++i) {
    const std::string& name = variants[i].predictor;
    if (!predictors.count(name))
      predictors[name] = name == "model" ? predict::WithLaneRoutes(predict::MakePredictor(ClosedLoopModel(model)), options.routes)
                                         : predict::MakePredictor(name);
    batch_variants.push_back({predictors[name].get(), variants[i].planner});
    if (name == "model") {
      char routes[80];
      std::snprintf(routes, sizeof(routes), " +routes (modes %d, threshold %g m)", options.routes.modes, options.routes.threshold_m);
      named[i].predictor = options.routes.enabled() ? model + routes : model;
    }
  }

  sim::BatchOptions batch = options.batch;
  batch.sim.route_source = sim::ParseRouteSource(options.route_source);
  batch.sim.agents = sim::ParseAgentPolicy(options.agents);
  batch.target_speed = [&](const std::string& id) { return sim::TargetSpeedFor(options.target_speed, id); };
  const std::string config =
      sim::BatchConfigJson(options.batch, named, options.target_speed, options.route_source, options.agents);
  batch.config_json = config;
  batch.lines = &out;
  batch.progress = options.progress ? &err : nullptr;
  batch.problems = &err;
  std::filesystem::create_directories(batch.out_dir);
  WriteFileAtomic(batch.out_dir + "/config.json", config);
  const sim::BatchSummary summary = sim::RunBatch(batch, batch_variants);
  out << "\n" << summary.table;
  if (batch.parts > 1)
    out << "part " << batch.part << " of " << batch.parts << ": merge the parts with `cogdrive sim --merge DIR... --out OUT`\n";
  out << "wrote " << batch.out_dir << "/summary.json, summary.csv and per-run metrics"
      << (batch.pictures > 0 ? ", snapshots.png, run.gif" : "") << "\n";
  return summary.skipped ? kExitSkipped : kExitOk;
}

int Demo(const DemoOptions& options, std::ostream& out, std::ostream& err) {
  const auto t0 = std::chrono::steady_clock::now();
  std::filesystem::create_directories(options.out_dir);
  // Built-in generated scenes: one per layout, fixed seed, generated once and reused.
  const std::string scenes_dir = options.out_dir + "/scenes";
  bool have_scenes = false;
  if (std::filesystem::is_directory(scenes_dir))
    for (const auto& e : std::filesystem::directory_iterator(scenes_dir))
      have_scenes = have_scenes || e.path().extension() == ".cdshard";
  if (!have_scenes) {
    generate::GenerateOptions g;
    g.out_dir = scenes_dir;
    g.num_scenes = options.num_scenes;
    g.seed = 2026;
    g.rare_share = 0.25;
    g.sim_duration_s = 45.0;
    g.progress = false;
    out << "== generating " << g.num_scenes << " interactive scenes with SUMO into " << scenes_dir << "\n";
    const generate::GenerateSummary summary = generate::Generate(g, nullptr);
    out << summary.BriefReport() << "\n";
  } else {
    out << "== reusing the generated scenes in " << scenes_dir << "\n";
  }
  SimCommandOptions sim_options;
  sim_options.batch.paths = {scenes_dir};
  sim_options.compare = true;
  sim_options.batch.out_dir = options.out_dir + "/generated";
  sim_options.batch.pictures = 2;
  sim_options.progress = false;
  out << "\n== closed loop on the generated scenes (ego = focal agent, from 4.0 s for 6 s)\n";
  int status = Sim(sim_options, out, err);

  const std::string data = options.data_dir.empty() ? COGDRIVE_SHARED_DATA : options.data_dir;
  const std::string av2 = data + "/av2";
  if (std::filesystem::is_directory(av2)) {
    SimCommandOptions real = sim_options;
    real.batch.paths = {av2};
    real.batch.pictures = 2;
    real.batch.out_dir = options.out_dir + "/av2";
    real.target_speed = "24520ce8=4,f4eaa49a=8,08a8b0c9=8,624a047f=8";  // ../shared/docs/DATA.md
    out << "\n== closed loop on the real Argoverse 2 scenes (ego AV, from 4.0 s for 6 s)\n";
    status = std::max(status, Sim(real, out, err));
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  out << "\ndemo finished in " << std::fixed << std::setprecision(1) << seconds << " s; pictures under "
      << options.out_dir << "/{generated,av2}/<scenario>/<predictor>+<planner>/\n";
  return status;
}

}  // namespace cogdrive::app
