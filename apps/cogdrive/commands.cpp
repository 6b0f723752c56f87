// The scene commands and the dataset commands: inspect, render, generate, eval (predict and
// plan in commands_plan.cpp, sim and demo in commands_sim.cpp).
#include "commands.h"

#include <filesystem>
#include <ostream>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"
#include "cogdrive/eval/submission.h"
#include "cogdrive/io/scene_summary.h"
#include "cogdrive/predict/baselines.h"
#include "cogdrive/viz/scene_render.h"

namespace cogdrive::app {

std::optional<Scenario> SelectScene(const std::string& path, const io::LoadOptions& load, int scene_index,
                                    const std::string& scenario_id, std::ostream& err, bool* skipped) {
  io::LoadSummary summary;
  std::string why;
  std::optional<Scenario> chosen = io::FindScene(path, load, scene_index, scenario_id, &summary, &why);
  io::ReportLoadProblems(summary, err);
  *skipped = summary.num_skipped > 0;
  if (!chosen) err << why << "\n";
  return chosen;
}

int Inspect(const InspectOptions& options, std::ostream& out, std::ostream& err) {
  bool header = false;
  const auto summary = io::ForEachScene(options.path, options.load, [&](const Scenario& s) {
    if (options.json) {
      out << io::SceneSummaryJson(s) << "\n";
      return true;
    }
    if (!header) out << io::SceneTableHeader();
    header = true;
    out << io::SceneTableRow(s);
    return true;
  });
  if (!options.json)
    out << summary.num_scenes << " scenes from " << summary.num_sources - summary.num_skipped
        << " sources\n";
  io::ReportLoadProblems(summary, err);
  return summary.num_skipped > 0 ? kExitSkipped : kExitOk;
}

int Render(const RenderOptions& options, std::ostream& out, std::ostream& err) {
  bool skipped = false;
  const std::optional<Scenario> chosen =
      SelectScene(options.path, options.load, options.scene_index, options.scenario_id, err, &skipped);
  if (!chosen) return kExitError;
  viz::SceneRenderOptions render;
  render.step = options.step;
  render.draw_future = options.future;
  render.half_width_m = options.half_width_m;
  viz::RenderScenePng(*chosen, render, options.out_png);
  out << "wrote " << options.out_png << " (scenario " << chosen->id << ")\n";
  return skipped ? kExitSkipped : kExitOk;
}

int Generate(const GenerateCommandOptions& options, std::ostream& out, std::ostream& err) {
  std::ostream* progress = options.run.progress ? &err : nullptr;
  if (options.run.parts > 1) {
    const generate::GeneratePartSummary part = generate::GeneratePart(options.run, progress);
    out << part.BriefReport() << "\n";
    return kExitOk;
  }
  const generate::GenerateSummary summary =
      options.merge.empty() ? generate::Generate(options.run, progress)
                            : generate::MergeParts(options.merge, options.run.out_dir, progress);
  out << summary.BriefReport() << "\n" << summary.Histogram();
  for (const auto& path : summary.shard_paths) out << "wrote " << path << "\n";
  return kExitOk;
}

int Eval(const EvalCommandOptions& options, std::ostream& out, std::ostream& err) {
  const int given = !options.predictor.empty() + !options.predictions.empty() + !options.model.empty() + !options.merge.empty();
  if (given != 1) throw ConfigError("eval", "give exactly one of --predictor, --predictions, --model, --merge");
  if (options.merge.empty() && options.data.empty()) throw ConfigError("--data", "required: the scenario file or folder");
  if (!options.merge.empty() && !options.data.empty()) throw ConfigError("--merge", "merges part files; no --data with it");
  if (options.eval.parts > 1 && options.part_file.empty())
    throw ConfigError("--part-file", "required with --parts > 1: where this part's results go for `eval --merge`");
  std::unique_ptr<predict::Predictor> predictor;
  if (!options.model.empty()) {
    predictor = predict::MakePredictor(predict::PredictorSpec{"", options.model, options.device, options.threads});
  } else if (!options.predictor.empty()) {
    predictor = predict::MakePredictor(options.predictor);
  }
  if (predictor) predictor = predict::WithParkedVehicles(predict::WithLaneRoutes(std::move(predictor), options.routes), options.parked);
  else if (options.routes.enabled()) throw ConfigError("--route-modes", "completes a predictor's or a model's forecasts, not --predictions or --merge");
  std::unique_ptr<eval::PredictionSource> source;
  if (predictor)
    source = std::make_unique<eval::PredictorSource>(*predictor, options.eval.targets);
  else if (!options.predictions.empty())
    source = std::make_unique<eval::FileSource>(options.predictions);
  eval::PredictionSet saved;
  const eval::EvalReport report =
      !options.merge.empty()
          ? eval::MergeEvalParts(options.merge)
          : eval::EvaluateDataset(options.data, options.load, options.eval, *source,
                                  options.save_predictions.empty() ? nullptr : &saved, options.progress ? &err : nullptr);
  if (!options.part_file.empty()) {
    WriteFileAtomic(options.part_file, eval::EvalPartJson(report, options.eval));
    err << "wrote " << options.part_file << " (part " << options.eval.part << " of " << options.eval.parts << ", "
        << report.scenes.size() << " scored scenes)\n";
  }
  if (!options.save_predictions.empty()) {
    eval::SubmissionOptions submission;  // the scored scenes' focal tracks give the scenario probabilities
    submission.focal_track_ids = eval::FocalTrackIds(report);
    eval::SavePredictions(options.save_predictions, saved, submission);
    err << "wrote " << options.save_predictions << " (" << saved.size() << " scenes)\n";
  }
  if (!options.per_scene.empty()) {
    WriteFileAtomic(options.per_scene, eval::SceneResultsJsonl(report));
    err << "wrote " << options.per_scene << " (" << report.scenes.size() << " scenes)\n";
  }
  if (!options.plot_dir.empty()) {
    std::filesystem::create_directories(options.plot_dir);
    const std::string png = (std::filesystem::path(options.plot_dir) / "calibration.png").string();
    eval::WriteCalibrationPlot(png, report);
    err << "wrote " << png << "\n";
  }
  out << (options.json ? eval::ReportJson(report) + "\n" : eval::ReportTable(report));
  if (report.num_timing_mismatch > 0)
    err << "warning: " << report.num_timing_mismatch << " scene(s) do not fit the predictor's timing, e.g. "
        << report.timing_mismatch << "\n";
  io::ReportLoadProblems(report.load, err);
  if (options.json)
    for (const auto& [id, reason] : report.excluded) err << "excluded: " << id << ": " << reason << "\n";
  return report.NumSkipped() > 0 ? kExitSkipped : kExitOk;
}

predict::PredictorSpec ClosedLoopModel(const std::string& checkpoint) {
  return predict::PredictorSpec{"", checkpoint, "cpu", 2};
}

std::string DefaultModelPath() {
  const std::string path = std::string(COGDRIVE_SOURCE_DIR) + "/models/cogdrive.pt";
  return std::filesystem::exists(path) ? path : std::string();
}

std::string DefaultModelPathFor(int observed_steps) {
  constexpr int kAv2ModelHistorySteps = 50;
  const std::string interaction = std::string(COGDRIVE_SOURCE_DIR) + "/models/cogdrive_interaction.pt";
  if (observed_steps < kAv2ModelHistorySteps && std::filesystem::exists(interaction)) return interaction;
  return DefaultModelPath();
}


}  // namespace cogdrive::app
