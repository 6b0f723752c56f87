// The one-scene model and planner commands: predict, plan.
#include "commands.h"

#include <ostream>

#include "cogdrive/core/error.h"
#include "cogdrive/io/dataset.h"
#include "cogdrive/planner/planner.h"
#include "cogdrive/sim/batch.h"
#include "cogdrive/predict/scene_prediction.h"
#include "cogdrive/sim/plan_step.h"
#include "cogdrive/viz/scene_render.h"

namespace cogdrive::app {

int Predict(const PredictCommandOptions& options, std::ostream& out, std::ostream& err) {
  if (!predict::CheckpointsSupported()) throw ConfigError("predict", "no model support in this build");
  bool skipped = false;
  const std::optional<Scenario> chosen =
      SelectScene(options.path, options.load, options.scene_index, options.scenario_id, err, &skipped);
  if (!chosen) return kExitError;
  const Scenario& scene = *chosen;
  const std::string model = options.model.empty() ? DefaultModelPathFor(scene.num_observed) : options.model;
  if (model.empty()) throw ConfigError("--model", "no shipped checkpoint (models/cogdrive.pt); give one");
  const std::unique_ptr<predict::Predictor> predictor =
      predict::MakePredictor(predict::PredictorSpec{"", model, options.device, options.threads});
  const predict::ScenePrediction p = predict::PredictScene(scene, *predictor, options.ego_id, options.interaction);
  viz::SceneRenderOptions render;
  render.draw_future = scene.num_timesteps > scene.num_observed;
  render.half_width_m = options.half_width_m;
  render.title = p.Title(scene.id, predictor->Name());
  viz::RenderForecastPng(scene, p.forecast, p.predicted_labels, p.true_labels, render, options.out_png);
  out << "wrote " << options.out_png << " (scenario " << scene.id << ", " << p.BriefReport() << ")\n"
      << p.LabelReport();
  return skipped ? kExitSkipped : kExitOk;
}

int Plan(const PlanCommandOptions& options, std::ostream& out, std::ostream& err) {
  const Scenario scene = io::ReadScene(options.path, options.load);
  planner::ScenarioProblemOptions problem_options;
  problem_options.ego_id = options.ego_id;
  problem_options.target_speed_mps = options.target_speed_mps;
  planner::PlannerOptions planner_options = sim::SingleCyclePlannerOptions();
  if (!options.config.empty()) sim::ApplyPlannerConfigFile(options.config, &planner_options);
  std::unique_ptr<predict::Predictor> predictor;
  std::string model = options.model;
  if (model.empty() && options.predictor.empty() && predict::CheckpointsSupported()) model = DefaultModelPath();
  if (!model.empty() && !options.predictor.empty())
    throw ConfigError("--model", "give --model or --predictor, not both");
  predictor = model.empty() ? predict::MakePredictor(options.predictor.empty() ? "lane-following" : options.predictor)
                            : predict::MakePredictor(ClosedLoopModel(model));
  predictor = predict::WithLaneRoutes(std::move(predictor), options.routes);
  planner::Planner planner(planner_options);
  std::string why;
  const auto step_plan =
      sim::PlanAtStep(scene, options.step, predictor.get(), nullptr, problem_options, planner, &why,
                      options.keep_parked);
  if (!step_plan) {
    err << scene.id << " step " << options.step << ": no planning problem: " << why << "\n";
    return kExitSkipped;
  }
  if (options.json)
    out << sim::PlanReportJson(scene, options.step, *step_plan, options.model.empty() ? predictor->Name() : options.model,
                               planner_options)
        << "\n";
  else
    out << sim::PlanReportText(scene, options.step, *step_plan, predictor->Name(), planner_options);
  if (!options.out_png.empty()) {
    sim::WritePlanPng(scene, options.step, *step_plan, options.half_width_m, options.out_png);
    if (!options.json) out << "wrote " << options.out_png << "\n";
  }
  return kExitOk;  // a verified or unverified fallback is an outcome: its status is printed
}

}  // namespace cogdrive::app
