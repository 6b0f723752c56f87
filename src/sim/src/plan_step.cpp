#include "cogdrive/sim/plan_step.h"

#include <algorithm>

#include "cogdrive/core/error.h"
#include "cogdrive/map/lane_graph.h"
#include "cogdrive/predict/parked.h"

namespace cogdrive::sim {

std::optional<StepPlan> PlanAtStep(const Scenario& scene, int step, predict::Predictor* predictor,
                                   const JointForecast* forecast,
                                   const planner::ScenarioProblemOptions& problem_options,
                                   planner::Planner& planner, std::string* why, bool keep_parked) {
  if ((predictor == nullptr) == (forecast == nullptr))
    throw ConfigError("plan", "give a predictor or a forecast (exactly one)");
  StepPlan out;
  out.ego_id = planner::EgoId(scene, problem_options);
  if (out.ego_id.empty()) throw ConfigError("ego", "scene " + scene.id + " has no ego track; name one");
  JointForecast made;
  if (forecast) {
    if (forecast->origin_step != step)
      throw ConfigError("forecast", "made at step " + std::to_string(forecast->origin_step) + ", planning scene " +
                                        scene.id + " at step " + std::to_string(step));
  } else {
    predict::PredictionRequest request;
    request.scenario = &scene;
    request.current_step = step;
    request.track_ids = planner::ForecastTracks(scene, step, problem_options);
    request.horizon_steps = planner.options().horizon_steps;
    request.ego_id = out.ego_id;
    request.horizon_steps = predict::ClampHorizon(*predictor, request.horizon_steps);
    if (!request.track_ids.empty()) {
      made = predictor->Predict(request);
      if (keep_parked && scene.map) predict::KeepParked(request, {}, LaneGraph(scene.map), &made);
    } else {
      made.dt_s = scene.dt_s;
      made.origin_step = step;
    }
    forecast = &made;
  }
  auto problem = planner::ProblemFromScenario(scene, step, *forecast, problem_options, why);
  if (!problem) return std::nullopt;
  out.problem = std::move(*problem);
  out.summary = planner.Plan(out.problem);
  return out;
}

}  // namespace cogdrive::sim
