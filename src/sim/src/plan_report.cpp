// `cogdrive plan`'s outputs of one planning cycle: its report (JSON or text) and its picture.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include <nlohmann/json.hpp>

#include "cogdrive/planner/safety.h"
#include "cogdrive/sim/plan_step.h"
#include "cogdrive/sim/render.h"
#include "cogdrive/viz/scene_render.h"

namespace cogdrive::sim {

namespace {

nlohmann::ordered_json Finite(double x) {
  return std::isfinite(x) ? nlohmann::ordered_json(x) : nlohmann::ordered_json(nullptr);
}

// The agent that comes closest to the executed trajectory, against the modes it answers for
// (id empty when none).
struct Closest {
  planner::SafetyReport report;
  std::string id;
};
Closest ClosestAgent(const StepPlan& step_plan, const planner::PlannerOptions& options) {
  Closest c;
  c.report = planner::ExecutedClearance(step_plan.summary, step_plan.problem.forecast, options);
  if (c.report.worst_agent >= 0) c.id = step_plan.problem.forecast.agents[c.report.worst_agent].id;
  return c;
}

}  // namespace

planner::PlannerOptions SingleCyclePlannerOptions() {
  planner::PlannerOptions o;
  o.max_sqp_iterations = 20;
  o.time_budget_s = 0.0;
  o.work_budget_qp_iterations = 2000;
  return o;
}

std::string PlanReportJson(const Scenario& scene, int step, const StepPlan& step_plan, const std::string& predictor,
                           const planner::PlannerOptions& options) {
  const planner::PlanningProblem& problem = step_plan.problem;
  const planner::PlanSummary& plan = step_plan.summary;
  const Closest closest = ClosestAgent(step_plan, options);
  nlohmann::ordered_json j;
  j["scenario_id"] = scene.id;
  j["step"] = step;
  j["ego"] = step_plan.ego_id;
  j["predictor"] = predictor;
  j["num_agents"] = problem.forecast.agents.size();
  j["num_modes"] = problem.forecast.NumModes();
  j["desired_speed_mps"] = problem.desired_speed_mps;
  j["status"] = planner::ToString(plan.status);
  j["fallback"] = planner::ToString(plan.fallback);
  j["verified_safe"] = plan.verified_safe;
  j["sqp_iterations"] = plan.sqp_iterations;
  j["qp_iterations"] = plan.qp_iterations;
  j["qp_rows"] = plan.qp_rows;
  j["budget_exhausted"] = plan.budget_exhausted;
  j["sharp_retry"] = plan.sharp_retry;
  j["planned_stop"] = plan.planned_stop;
  j["branches"] = plan.tree.branches.size();
  j["solve_time_ms"] = 1e3 * plan.total_time_s;
  j["qp_time_ms"] = 1e3 * plan.qp_time_s;
  j["cost"] = Finite(plan.cost);
  j["min_clearance_m"] = Finite(plan.margins.collision_m);
  j["min_corridor_margin_m"] = Finite(plan.margins.corridor_m);
  j["max_slack_m"] = Finite(plan.margins.max_slack);
  j["within_limits"] = plan.margins.limits.within_limits;
  if (!closest.id.empty()) {
    nlohmann::ordered_json c;
    c["id"] = closest.id;
    const Track* track = scene.FindTrack(closest.id);
    c["type"] = track ? ToString(track->type) : "unknown";
    c["mode"] = closest.report.worst_mode;
    c["t_s"] = closest.report.worst_time_s;
    c["clearance_m"] = Finite(closest.report.min_clearance_m);
    j["closest_agent"] = c;
  }
  j["ego_forecast_modes"] = problem.ego_forecast.modes.size();
  // A fallback's blocker, or what holds a plan (its margin to the bound instead of an amount).
  auto row_json = [](const planner::Blocker& b, const char* amount_key) {
    nlohmann::ordered_json r;
    r["kind"] = b.kind;
    if (!b.agent_id.empty()) r["agent"] = b.agent_id;
    if (b.mode >= 0) r["mode"] = b.mode;
    r["t_s"] = b.t_s;
    r[amount_key] = Finite(b.amount);
    if (!b.detail.empty()) r["detail"] = b.detail;
    return r;
  };
  if (!plan.blocker.kind.empty()) j["blocker"] = row_json(plan.blocker, "amount");
  if (!plan.limiter.kind.empty()) j["limiter"] = row_json(plan.limiter, "margin_m");
  j["message"] = plan.message;
  return j.dump();
}

std::string PlanReportText(const Scenario& scene, int step, const StepPlan& step_plan, const std::string& predictor,
                           const planner::PlannerOptions& options) {
  const JointForecast& forecast = step_plan.problem.forecast;
  const planner::PlanSummary& plan = step_plan.summary;
  std::ostringstream out;
  out << scene.id << " step " << step << " ego " << step_plan.ego_id << ", " << forecast.agents.size()
      << " agents x " << forecast.NumModes() << " modes (" << predictor << "): " << plan.BriefReport() << "\n";
  const Closest closest = ClosestAgent(step_plan, options);
  if (!plan.blocker.kind.empty()) out << "blocked by: " << plan.blocker.Describe() << "\n";
  if (!plan.limiter.kind.empty()) out << "held by: " << plan.limiter.DescribeLimit() << "\n";
  if (!closest.id.empty())
    out << "closest agent " << closest.id << " (mode " << closest.report.worst_mode << ", t="
        << closest.report.worst_time_s << " s): clearance " << closest.report.min_clearance_m << " m\n";
  return out.str();
}

void WritePlanPng(const Scenario& scene, int step, const StepPlan& step_plan, double half_width_m,
                  const std::string& png_path) {
  const planner::PlanningProblem& problem = step_plan.problem;
  const planner::PlanSummary& plan = step_plan.summary;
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
  std::snprintf(title, sizeof(title), "%.8s  t=%d  plan: %s, %d branch%s", scene.id.c_str(), step,
                planner::ToString(plan.status), static_cast<int>(plan.tree.branches.size()),
                plan.tree.branches.size() == 1 ? "" : "es");
  render.title = title;
  viz::CanvasOptions canvas_options;
  canvas_options.width_px = render.width_px;
  canvas_options.height_px = render.height_px;
  viz::Canvas canvas(canvas_options);
  viz::DrawScene(canvas, scene, render);
  DrawPlanOverlay(canvas, scene, step, problem.corridor, problem.forecast, plan.tree);
  viz::DrawSceneAnnotations(canvas, scene, render, PlanLegend());
  canvas.WritePng(png_path);
}

}  // namespace cogdrive::sim
