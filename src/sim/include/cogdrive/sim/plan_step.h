// cogdrive/sim/plan_step.h — one planning cycle on a recorded scene at one observed step, as
// `cogdrive plan` and the Python package's Planner.plan make it: the ego's neighbours (and
// the ego itself, whose own modes are the nominal) forecast by a predictor, the problem from
// the map's lane route (planner/scenario_problem.h), one Planner::Plan.
//
// Example:
//   planner::Planner planner(options);
//   std::string why;
//   auto step = sim::PlanAtStep(scene, 49, &predictor, nullptr, {}, planner, &why);
//   if (!step) std::cerr << why;         // no planning problem (the ego is on no lane)
//   else use(step->summary);             // a fallback is a result, in summary.status
#pragma once

#include <optional>
#include <string>

#include "cogdrive/core/forecast.h"
#include "cogdrive/core/scenario.h"
#include "cogdrive/planner/planner.h"
#include "cogdrive/planner/problem.h"
#include "cogdrive/planner/scenario_problem.h"
#include "cogdrive/predict/predictor.h"

namespace cogdrive::sim {

struct StepPlan {
  std::string ego_id;
  planner::PlanningProblem problem;  // what was planned against (corridor, agents' forecast)
  planner::PlanSummary summary;
};

// Plans at observed step `step` with `planner` (its options give the horizon; a warm start
// when it planned the previous cycle). The forecast: `forecast` when given (made at `step`;
// it must include the ego for the nominal), else `predictor` asked for
// planner::ForecastTracks over the planner's horizon, capped at the predictor's maximum, and
// conditioned on the ego. std::nullopt with *why when there is no planning problem. Throws
// ConfigError when the scene has no ego track under `problem_options` or both/neither of
// predictor and forecast are given, ConfigError when the forecast was made at another step,
// cogdrive::Error on malformed input (as ProblemFromScenario). keep_parked: the predictor's
// forecast keeps parked cars standing (predict/parked.h, as SimOptions::keep_parked); a given
// forecast is used as it is.
std::optional<StepPlan> PlanAtStep(const Scenario& scene, int step, predict::Predictor* predictor,
                                   const JointForecast* forecast,
                                   const planner::ScenarioProblemOptions& problem_options,
                                   planner::Planner& planner, std::string* why, bool keep_parked = true);

// The options of one cold-started planning cycle (`cogdrive plan`), not a real-time loop:
// more SQP iterations (20) than a warm-started tick needs, and a deterministic work budget
// (2000 QP iterations, no wall clock), so the same command gives the same plan on any
// machine.
planner::PlannerOptions SingleCyclePlannerOptions();

// What `cogdrive plan` prints about a StepPlan made at `step` of `scene` with `options`: with
// the agent that comes closest to the executed trajectory (planner::ExecutedClearance
// against the modes it answers for). `predictor` names the forecaster (its name, or the
// checkpoint's path).
// JSON: one object on one line, no newline; metres, seconds, m/s; solve and QP times in ms;
// a non-finite number is null.
std::string PlanReportJson(const Scenario& scene, int step, const StepPlan& plan, const std::string& predictor,
                           const planner::PlannerOptions& options);
// Text: "SCENARIO step T ego ID, A agents x K modes (PREDICTOR): BRIEF REPORT", then the
// blocker ("blocked by: ...", a fallback) or the limiter ("held by: ...", a plan a row holds:
// planner::PlanSummary::limiter) and the closest agent when there are, one line each (each
// ends with "\n"). The JSON has them as "blocker" and "limiter" objects.
std::string PlanReportText(const Scenario& scene, int step, const StepPlan& plan, const std::string& predictor,
                           const planner::PlannerOptions& options);

// The plan as a PNG: the scene at `step` (map, agents, trails), the corridor and reference
// path, every forecast mode of the planned-against agents, the root and the branches
// (DrawPlanOverlay). View: the middle of the executed path, half-width `half_width_m`, or
// for 0 wide enough for that path plus 15 m (at least 25 m). Throws cogdrive::Error when the
// file cannot be written.
void WritePlanPng(const Scenario& scene, int step, const StepPlan& plan, double half_width_m,
                  const std::string& png_path);

}  // namespace cogdrive::sim
