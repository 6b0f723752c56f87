#include "commands.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <map>
#include <ostream>

#include <nlohmann/json.hpp>

#include "cogdrive/core/error.h"
#include "cogdrive/eval/submission.h"
#include "cogdrive/map/map.h"
#include "cogdrive/viz/scene_render.h"
#include "cogdrive/planner/planner.h"
#include "cogdrive/planner/safety.h"
#include "cogdrive/planner/scenario_problem.h"
#include "cogdrive/core/interaction_mode.h"
#include "cogdrive/sim/batch.h"
#include "cogdrive/sim/plan_step.h"
#include "cogdrive/sim/render.h"
#include "cogdrive/core/file_util.h"
#include "cogdrive/predict/baselines.h"

namespace cogdrive::app {

namespace {

nlohmann::ordered_json SceneJson(const Scenario& s) {
  nlohmann::ordered_json j;
  j["scenario_id"] = s.id;
  j["source"] = s.source;
  j["city"] = s.city;
  j["focal_track_id"] = s.focal_track_id;
  j["ego_track_id"] = s.ego_track_id;
  j["num_tracks"] = s.tracks.size();
  j["num_timesteps"] = s.num_timesteps;
  j["num_observed"] = s.num_observed;
  j["dt_s"] = s.dt_s;
  j["num_lane_segments"] = s.map ? s.map->lane_segments.size() : 0;
  j["num_crossings"] = s.map ? s.map->crossings.size() : 0;
  j["num_drivable_areas"] = s.map ? s.map->drivable_areas.size() : 0;
  std::map<std::string, int> types, categories;
  for (const auto& t : s.tracks) {
    ++types[ToString(t.type)];
    ++categories[ToString(t.category)];
  }
  j["object_types"] = types;
  j["categories"] = categories;
  j["path"] = s.source_path;
  return j;
}

// The scene of a source picked by id, or else by its index; std::nullopt (reported on
// `err`) when there is no such scene. *skipped tells whether bad sources were skipped.
std::optional<Scenario> SelectScene(const std::string& path, const io::LoadOptions& load,
                                    int scene_index, const std::string& scenario_id,
                                    std::ostream& err, bool* skipped) {
  std::optional<Scenario> chosen;
  int index = 0;
  const auto summary = io::ForEachScene(path, load, [&](const Scenario& s) {
    const bool match = scenario_id.empty() ? index == scene_index : s.id == scenario_id;
    ++index;
    if (match) chosen = s;
    return !match;
  });
  io::ReportLoadProblems(summary, err);
  *skipped = summary.num_skipped > 0;
  if (!chosen)
    err << path << ": no scene "
        << (scenario_id.empty() ? "#" + std::to_string(scene_index) : "'" + scenario_id + "'")
        << " (found " << index << ")\n";
  return chosen;
}

}  // namespace

int Inspect(const InspectOptions& options, std::ostream& out, std::ostream& err) {
  bool header = false;
  const auto summary = io::ForEachScene(options.path, options.load, [&](const Scenario& s) {
    if (options.json) {
      out << SceneJson(s).dump() << "\n";
      return true;
    }
    if (!header) {
      out << std::left << std::setw(46) << "scenario_id" << std::setw(24) << "city"
          << std::setw(10) << "focal" << std::right << std::setw(7) << "tracks" << std::setw(7)
          << "steps" << std::setw(6) << "obs" << std::setw(7) << "lanes" << std::setw(6)
          << "cross" << std::setw(7) << "areas" << "\n";
      header = true;
    }
    out << std::left << std::setw(46) << s.id << std::setw(24) << s.city << std::setw(10)
        << s.focal_track_id << std::right << std::setw(7) << s.tracks.size() << std::setw(7)
        << s.num_timesteps << std::setw(6) << s.num_observed << std::setw(7)
        << (s.map ? s.map->lane_segments.size() : 0) << std::setw(6)
        << (s.map ? s.map->crossings.size() : 0) << std::setw(7)
        << (s.map ? s.map->drivable_areas.size() : 0) << "\n";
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
    if (!options.model_factory) throw ConfigError("--model", "no model support in this build");
    predictor = options.model_factory(options.model);
  } else if (!options.predictor.empty()) {
    predictor = predict::MakePredictor(options.predictor);
  }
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
    eval::SavePredictions(options.save_predictions, saved);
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

int Predict(const PredictCommandOptions& options, std::ostream& out, std::ostream& err) {
  if (!options.model_factory) throw ConfigError("predict", "no model support in this build");
  bool skipped = false;
  const std::optional<Scenario> chosen =
      SelectScene(options.path, options.load, options.scene_index, options.scenario_id, err, &skipped);
  if (!chosen) return kExitError;
  const Scenario& scene = *chosen;
  const std::string model = options.model.empty() ? DefaultModelPathFor(scene.num_observed) : options.model;
  if (model.empty()) throw ConfigError("--model", "no shipped checkpoint (models/cogdrive.pt); give one");
  const std::unique_ptr<predict::Predictor> owned = options.model_factory(model);
  predict::Predictor& predictor = *owned;
  const int current = scene.num_observed - 1;
  predict::PredictionRequest request{&scene, current, {}, scene.num_timesteps - scene.num_observed, {}};
  request.ego_id = options.ego_id;
  if (request.ego_id.empty())
    if (const Track* ego = scene.Ego(); ego && ego->ValidAt(current)) request.ego_id = ego->id;
  if (request.horizon_steps < 1) request.horizon_steps = 60;
  if (predictor.MaxHorizonSteps() > 0) request.horizon_steps = std::min(request.horizon_steps, predictor.MaxHorizonSteps());
  const JointForecast forecast = predictor.Predict(request);
  const int K = forecast.NumModes();
  int best = 0;
  for (int k = 1; k < K; ++k)
    if (forecast.mode_probabilities[k] > forecast.mode_probabilities[best]) best = k;

  // The scene with its future replaced by the most probable joint mode: its labels are the
  // predicted interaction modes.
  Scenario predicted = scene;
  predicted.num_timesteps = current + 1 + forecast.NumSteps();
  predicted.timestamps_ns.resize(std::min<size_t>(predicted.timestamps_ns.size(), predicted.num_timesteps));
  for (auto& track : predicted.tracks) {
    track.states.resize(predicted.num_timesteps);
    for (int t = current + 1; t < predicted.num_timesteps; ++t) track.states[t] = AgentState{};
    if (const AgentForecastTrack* f = forecast.Find(track.id)) {
      for (int t = 0; t < forecast.NumSteps(); ++t) {
        const ForecastState& st = f->modes[best][t];
        AgentState& a = track.states[current + 1 + t];
        a.valid = true;
        a.x = st.x;
        a.y = st.y;
        a.heading = st.heading;
      }
    }
  }
  const auto predicted_labels = ComputeInteractionLabels(predicted, options.interaction);
  const bool has_future = scene.num_timesteps > scene.num_observed;
  const auto true_labels = has_future ? ComputeInteractionLabels(scene, options.interaction)
                                      : std::vector<InteractionLabel>{};

  viz::SceneRenderOptions render;
  render.draw_future = has_future;
  render.half_width_m = options.half_width_m;
  render.title = scene.id + "  " + predictor.Name() + ": K=" + std::to_string(K) + " joint futures, best p=" +
                 std::to_string(forecast.mode_probabilities.empty() ? 0.0 : forecast.mode_probabilities[best]).substr(0, 4);
  viz::CanvasOptions canvas_options;
  canvas_options.width_px = render.width_px;
  canvas_options.height_px = render.height_px;
  viz::Canvas canvas(canvas_options);
  viz::DrawScene(canvas, scene, render);
  viz::DrawJointForecast(canvas, scene, current, forecast);
  for (const auto& label : predicted_labels) {
    const Track* track = scene.FindTrack(label.neighbor_id);
    if (!track || !track->states[current].valid) continue;
    std::string text = InteractionModeName(label.mode);
    for (const auto& t : true_labels)
      if (t.neighbor_id == label.neighbor_id) text += std::string(" (gt ") + InteractionModeName(t.mode) + ")";
    const viz::Color c = label.mode > 0 ? viz::Color{0.75, 0.1, 0.1, 1} : label.mode < 0 ? viz::Color{0.1, 0.3, 0.8, 1}
                                                                                        : viz::Color{0.3, 0.3, 0.3, 1};
    canvas.DrawText(track->states[current].position(), text, c, 15, {0, -22});
  }
  viz::DrawSceneAnnotations(canvas, scene, render,
                            {{"forecast (darker = more probable)", {0.3, 0.3, 0.3, 1}, true, false}});
  canvas.WritePng(options.out_png);
  out << "wrote " << options.out_png << " (scenario " << scene.id << ", " << forecast.agents.size()
      << " agents, " << K << " joint modes, best mode p = " << forecast.mode_probabilities[best]
      << ", conditioned on " << (request.ego_id.empty() ? "the focal " + scene.focal_track_id : "the ego " + request.ego_id)
      << ")\n";
  for (const auto& label : predicted_labels)
    out << "  " << label.neighbor_id << ": predicted " << InteractionModeName(label.mode) << "\n";
  return skipped ? kExitSkipped : kExitOk;
}

namespace {

// The tree over the forecasts: scene (map, agents, trails), corridor and reference path,
// every forecast mode of the planned-against agents, then the root and the branches.
void DrawPlan(const Scenario& scene, int step, const planner::PlanningProblem& problem,
              const planner::PlanSummary& plan, double half_width_m,
              const std::string& png_path) {
  viz::SceneRenderOptions render;
  render.step = step;
  // View: around the middle of the executed path, wide enough for it and the agents near it.
  Vec2 lo{problem.ego.x, problem.ego.y}, hi = lo;
  for (const planner::TrajectoryPoint& p : plan.execute) {
    lo = {std::min(lo.x, p.x), std::min(lo.y, p.y)};
    hi = {std::max(hi.x, p.x), std::max(hi.y, p.y)};
  }
  render.center_m = 0.5 * (lo + hi);
  render.half_width_m =
      half_width_m > 0 ? half_width_m : std::max(25.0, 0.5 * std::max(hi.x - lo.x, hi.y - lo.y) + 15.0);
  char title[200];
  std::snprintf(title, sizeof(title), "%.8s  t=%d  plan: %s, %d branch%s", scene.id.c_str(),
                step, planner::ToString(plan.status),
                static_cast<int>(plan.tree.branches.size()),
                plan.tree.branches.size() == 1 ? "" : "es");
  render.title = title;
  viz::CanvasOptions canvas_options;
  canvas_options.width_px = render.width_px;
  canvas_options.height_px = render.height_px;
  viz::Canvas canvas(canvas_options);
  viz::DrawScene(canvas, scene, render);
  sim::DrawPlanOverlay(canvas, scene, step, problem.corridor, problem.forecast, plan.tree);
  viz::DrawSceneAnnotations(canvas, scene, render, sim::PlanLegend());
  canvas.WritePng(png_path);
}

nlohmann::ordered_json Finite(double x) {
  return std::isfinite(x) ? nlohmann::ordered_json(x) : nlohmann::ordered_json(nullptr);
}

}  // namespace

int Plan(const PlanCommandOptions& options, std::ostream& out, std::ostream& err) {
  const Scenario scene = io::ReadScene(options.path, options.load);
  planner::ScenarioProblemOptions problem_options;
  problem_options.ego_id = options.ego_id;
  problem_options.target_speed_mps = options.target_speed_mps;
  // One cold-started cycle, not a real-time loop: more SQP iterations and time than a
  // warm-started tick needs.
  // A deterministic work budget, no wall clock: the same command gives the same plan on any
  // machine.
  planner::PlannerOptions planner_options;
  planner_options.max_sqp_iterations = 20;
  planner_options.time_budget_s = 0.0;
  planner_options.work_budget_qp_iterations = 2000;
  std::unique_ptr<predict::Predictor> predictor;
  std::string model = options.model;
  if (model.empty() && options.predictor.empty() && options.model_factory) model = DefaultModelPath();
  if (!model.empty() && !options.predictor.empty())
    throw ConfigError("--model", "give --model or --predictor, not both");
  if (!model.empty()) {
    if (!options.model_factory) throw ConfigError("--model", "no model support in this build");
    predictor = options.model_factory(model);
  } else {
    predictor = predict::MakePredictor(options.predictor.empty() ? "lane-following" : options.predictor);
  }
  planner::Planner planner(planner_options);
  std::string why;
  const auto step_plan =
      sim::PlanAtStep(scene, options.step, predictor.get(), nullptr, problem_options, planner, &why);
  if (!step_plan) {
    err << scene.id << " step " << options.step << ": no planning problem: " << why << "\n";
    return kExitSkipped;
  }
  const planner::PlanningProblem* problem = &step_plan->problem;
  const std::string& ego_id = step_plan->ego_id;
  const planner::PlanSummary& plan = step_plan->summary;
  // The agent that comes closest to the executed trajectory, against the modes it answers for.
  const planner::SafetyReport closest = planner::ExecutedClearance(plan, problem->forecast, planner_options);
  const std::string closest_id =
      closest.worst_agent >= 0 ? problem->forecast.agents[closest.worst_agent].id : "";
  if (options.json) {
    nlohmann::ordered_json j;
    j["scenario_id"] = scene.id;
    j["step"] = options.step;
    j["ego"] = ego_id;
    j["predictor"] = options.model.empty() ? predictor->Name() : options.model;
    j["num_agents"] = problem->forecast.agents.size();
    j["num_modes"] = problem->forecast.NumModes();
    j["desired_speed_mps"] = problem->desired_speed_mps;
    j["status"] = planner::ToString(plan.status);
    j["fallback"] = planner::ToString(plan.fallback);
    j["verified_safe"] = plan.verified_safe;
    j["sqp_iterations"] = plan.sqp_iterations;
    j["qp_iterations"] = plan.qp_iterations;
    j["branches"] = plan.tree.branches.size();
    j["solve_time_ms"] = 1e3 * plan.total_time_s;
    j["qp_time_ms"] = 1e3 * plan.qp_time_s;
    j["cost"] = Finite(plan.cost);
    j["min_clearance_m"] = Finite(plan.margins.collision_m);
    j["min_corridor_margin_m"] = Finite(plan.margins.corridor_m);
    j["max_slack_m"] = Finite(plan.margins.max_slack);
    j["within_limits"] = plan.margins.limits.within_limits;
    if (!closest_id.empty()) {
      nlohmann::ordered_json c;
      c["id"] = closest_id;
      const Track* track = scene.FindTrack(closest_id);
      c["type"] = track ? ToString(track->type) : "unknown";
      c["mode"] = closest.worst_mode;
      c["t_s"] = closest.worst_time_s;
      c["clearance_m"] = Finite(closest.min_clearance_m);
      j["closest_agent"] = c;
    }
    j["ego_forecast_modes"] = problem->ego_forecast.modes.size();
    if (!plan.blocker.kind.empty()) {
      nlohmann::ordered_json b;
      b["kind"] = plan.blocker.kind;
      if (!plan.blocker.agent_id.empty()) b["agent"] = plan.blocker.agent_id;
      if (plan.blocker.mode >= 0) b["mode"] = plan.blocker.mode;
      b["t_s"] = plan.blocker.t_s;
      b["amount"] = Finite(plan.blocker.amount);
      if (!plan.blocker.detail.empty()) b["detail"] = plan.blocker.detail;
      j["blocker"] = b;
    }
    j["message"] = plan.message;
    out << j.dump() << "\n";
  } else {
    out << scene.id << " step " << options.step << " ego " << ego_id << ", "
        << problem->forecast.agents.size() << " agents x " << problem->forecast.NumModes()
        << " modes (" << predictor->Name() << "): " << plan.BriefReport() << "\n";
    if (!plan.blocker.kind.empty()) out << "blocked by: " << plan.blocker.Describe() << "\n";
    if (!closest_id.empty())
      out << "closest agent " << closest_id << " (mode " << closest.worst_mode << ", t="
          << closest.worst_time_s << " s): clearance " << closest.min_clearance_m << " m\n";
  }
  if (!options.out_png.empty()) {
    DrawPlan(scene, options.step, *problem, plan, options.half_width_m, options.out_png);
    if (!options.json) out << "wrote " << options.out_png << "\n";
  }
  return kExitOk;  // a verified or unverified fallback is an outcome: its status is printed
}


namespace {

// Target speed of one scene from a spec "V" or "PREFIX=V,...,*=V"; -1 (auto) when no entry
// matches. Throws ConfigError on a malformed spec.
double TargetSpeedFor(const std::string& spec, const std::string& scenario_id) {
  if (spec.empty()) return -1.0;
  auto parse = [&](const std::string& text) {
    size_t used = 0;
    double v = -1;
    try {
      v = std::stod(text, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != text.size() || !(v >= 0) || !std::isfinite(v))
      throw ConfigError("--target-speed", "expected a speed >= 0 in m/s, got '" + text + "' in '" + spec + "'");
    return v;
  };
  if (spec.find('=') == std::string::npos) return parse(spec);
  double fallback = -1.0;
  size_t begin = 0;
  while (begin <= spec.size()) {
    const size_t end = std::min(spec.find(',', begin), spec.size());
    const std::string item = spec.substr(begin, end - begin);
    const size_t eq = item.find('=');
    if (eq == std::string::npos || eq == 0)
      throw ConfigError("--target-speed", "expected PREFIX=V entries separated by commas, got '" + item + "'");
    const std::string prefix = item.substr(0, eq);
    const double v = parse(item.substr(eq + 1));
    if (prefix == "*") fallback = v;
    else if (scenario_id.rfind(prefix, 0) == 0) return v;
    begin = end + 1;
  }
  return fallback;
}

nlohmann::ordered_json SimConfigJson(const SimCommandOptions& o, const std::vector<SimVariant>& variants,
                                     const std::string& model) {
  const sim::SimOptions& s = o.batch.sim;
  const planner::PlannerOptions& p = s.planner;
  nlohmann::ordered_json j;
  j["paths"] = o.batch.paths;
  j["ego"] = s.ego_id;
  j["start_s"] = s.start_s;
  j["duration_s"] = s.duration_s;
  j["target_speed"] = o.target_speed.empty() ? "auto (logged speed clamped to [3, 15] m/s)" : o.target_speed;
  j["route"] = s.route;
  j["route_source"] = o.route_source;
  j["agents"] = o.agents;
  s.idm.ForEachField([&](const char* name, double value) { j["idm"][name] = value; });
  s.sumo.ForEachField([&](const char* name, const auto& value) { j["sumo"][name] = value; });
  j["route_length_m"] = s.route_length_m;
  j["agent_radius_m"] = s.agent_radius_m;
  j["ignore_followers"] = s.ignore_followers;
  nlohmann::ordered_json v = nlohmann::ordered_json::array();
  for (const auto& x : variants) v.push_back({{"predictor", x.predictor == "model" ? model : x.predictor}, {"planner", sim::ToString(x.planner)}});
  j["variants"] = v;
  j["planner"] = {{"horizon_steps", p.horizon_steps}, {"dt_s", p.dt_s}, {"branch_time_s", p.branch_time_s},
                  {"clearance_m", p.clearance_m}, {"risk_beta", p.risk_beta},
                  {"min_mode_probability", p.min_mode_probability}, {"max_branches", p.max_branches},
                  {"max_sqp_iterations", p.max_sqp_iterations}, {"max_sqp_iterations_warm", p.max_sqp_iterations_warm},
                  {"time_budget_s", p.time_budget_s}, {"work_budget_qp_iterations", p.work_budget_qp_iterations},
                  {"budget", sim::BudgetDescription(p)}, {"max_back_off_m", p.max_back_off_m},
                  {"max_ego_lateral_std_m", p.max_ego_lateral_std_m}, {"nominal_weight", p.weights.nominal},
                  {"excuse_followers", p.responsibility.excuse_followers},
                  {"excuse_stopped_ego", p.responsibility.excuse_stopped_ego}};
  auto limits = [](const planner::VehicleLimits& l) {
    return nlohmann::ordered_json{{"max_speed_mps", l.max_speed_mps}, {"max_acceleration", l.max_acceleration},
                                  {"max_deceleration", l.max_deceleration}, {"max_jerk", l.max_jerk},
                                  {"max_steering_rad", l.max_steering_rad}, {"max_steering_rate", l.max_steering_rate},
                                  {"max_curvature", l.max_curvature}};
  };
  j["planner"]["limits"] = limits(p.limits);
  j["plant_limits"] = limits(s.plant_limits);
  j["ego_geometry"] = {{"length_m", p.geometry.length_m}, {"width_m", p.geometry.width_m}, {"wheelbase_m", p.geometry.wheelbase_m}};
  return j;
}


}  // namespace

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
  TargetSpeedFor(options.target_speed, "");  // malformed specs fail before any work
  std::string model = options.model;
  if (model.empty() && options.predictors.empty() && options.model_factory) model = DefaultModelPath();  // none: lane-following
  if (!model.empty() && !options.model_factory) throw ConfigError("--model", "no model support in this build");

  std::vector<SimVariant> variants;
  const std::string main_predictor = model.empty() ? "lane-following" : "model";
  if (options.compare) {
    variants.push_back({main_predictor, sim::PlannerVariant::kTree});
    variants.push_back({model.empty() ? "constant-velocity" : "lane-following", sim::PlannerVariant::kTree});
    variants.push_back({main_predictor, sim::PlannerVariant::kSingleMode});
  } else {
    std::vector<std::string> predictors = options.predictors;
    if (predictors.empty()) predictors.push_back(main_predictor);
    std::vector<std::string> planners = options.planners;
    if (planners.empty()) planners.push_back("tree");
    for (const auto& pr : predictors)
      for (const auto& pl : planners) variants.push_back({pr, sim::ParsePlannerVariant(pl)});
  }
  // Predictors, made once.
  std::map<std::string, std::unique_ptr<predict::Predictor>> predictors;
  std::vector<sim::BatchVariant> batch_variants;
  for (const auto& v : variants) {
    if (!predictors.count(v.predictor))
      predictors[v.predictor] = v.predictor == "model" ? options.model_factory(model) : predict::MakePredictor(v.predictor);
    batch_variants.push_back({predictors[v.predictor].get(), v.planner});
  }

  sim::BatchOptions batch = options.batch;
  batch.sim.route_source = sim::ParseRouteSource(options.route_source);
  batch.sim.agents = sim::ParseAgentPolicy(options.agents);
  batch.target_speed = [&](const std::string& id) { return TargetSpeedFor(options.target_speed, id); };
  const std::string config = SimConfigJson(options, variants, model).dump(2) + "\n";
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
  sim_options.model_factory = options.model_factory;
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
