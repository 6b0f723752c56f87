// The configuration side of a batch: target speeds by scene, the variants, the resolved
// config.json.
#include <algorithm>
#include <cmath>

#include <nlohmann/json.hpp>

#include "cogdrive/core/error.h"
#include "cogdrive/sim/batch.h"

namespace cogdrive::sim {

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

std::vector<NamedVariant> SelectVariants(bool compare, const std::string& main_predictor,
                                         const std::vector<std::string>& predictors,
                                         const std::vector<std::string>& planners) {
  std::vector<NamedVariant> variants;
  if (compare) {
    variants.push_back({main_predictor, PlannerVariant::kTree});
    variants.push_back({main_predictor == "lane-following" ? "constant-velocity" : "lane-following",
                        PlannerVariant::kTree});
    variants.push_back({main_predictor, PlannerVariant::kSingleMode});
    return variants;
  }
  std::vector<std::string> names = predictors;
  if (names.empty()) names.push_back(main_predictor);
  std::vector<std::string> kinds = planners;
  if (kinds.empty()) kinds.push_back("tree");
  for (const auto& pr : names)
    for (const auto& pl : kinds) variants.push_back({pr, ParsePlannerVariant(pl)});
  return variants;
}

std::string BatchConfigJson(const BatchOptions& batch, const std::vector<NamedVariant>& variants,
                            const std::string& target_speed, const std::string& route_source,
                            const std::string& agents) {
  const SimOptions& s = batch.sim;
  const planner::PlannerOptions& p = s.planner;
  nlohmann::ordered_json j;
  j["paths"] = batch.paths;
  j["ego"] = s.ego_id;
  j["start_s"] = s.start_s;
  j["duration_s"] = s.duration_s;
  j["target_speed"] = target_speed.empty() ? "auto (logged speed clamped to [3, 15] m/s)" : target_speed;
  j["route"] = s.route;
  j["route_source"] = route_source;
  j["agents"] = agents;
  s.idm.ForEachField([&](const char* name, double value) { j["idm"][name] = value; });
  s.sumo.ForEachField([&](const char* name, const auto& value) { j["sumo"][name] = value; });
  j["route_length_m"] = s.route_length_m;
  j["agent_radius_m"] = s.agent_radius_m;
  j["ignore_followers"] = s.ignore_followers;
  nlohmann::ordered_json v = nlohmann::ordered_json::array();
  for (const auto& x : variants) v.push_back({{"predictor", x.predictor}, {"planner", ToString(x.planner)}});
  j["variants"] = v;
  j["planner"] = {{"horizon_steps", p.horizon_steps}, {"dt_s", p.dt_s}, {"branch_time_s", p.branch_time_s},
                  {"clearance_m", p.clearance_m}, {"risk_beta", p.risk_beta},
                  {"min_mode_probability", p.min_mode_probability}, {"max_branches", p.max_branches},
                  {"max_sqp_iterations", p.max_sqp_iterations}, {"max_sqp_iterations_warm", p.max_sqp_iterations_warm},
                  {"time_budget_s", p.time_budget_s}, {"work_budget_qp_iterations", p.work_budget_qp_iterations},
                  {"budget", BudgetDescription(p)}, {"max_back_off_m", p.max_back_off_m},
                  {"back_off_hold_s", p.back_off_hold_s},
                  {"max_ego_lateral_std_m", p.max_ego_lateral_std_m}, {"nominal_weight", p.weights.nominal},
                  {"excuse_followers", p.responsibility.excuse_followers},
                  {"excuse_stopped_ego", p.responsibility.excuse_stopped_ego},
                  {"excuse_yielding", p.responsibility.excuse_yielding},
                  {"yield_deceleration_mps2", p.responsibility.yield_deceleration_mps2},
                  {"min_yielding_length_m", p.responsibility.min_yielding_length_m}};
  auto limits = [](const planner::VehicleLimits& l) {
    return nlohmann::ordered_json{{"max_speed_mps", l.max_speed_mps}, {"max_acceleration", l.max_acceleration},
                                  {"max_deceleration", l.max_deceleration}, {"max_jerk", l.max_jerk},
                                  {"max_steering_rad", l.max_steering_rad}, {"max_steering_rate", l.max_steering_rate},
                                  {"max_curvature", l.max_curvature}};
  };
  j["planner"]["limits"] = limits(p.limits);
  j["plant_limits"] = limits(s.plant_limits);
  j["ego_geometry"] = {{"length_m", p.geometry.length_m}, {"width_m", p.geometry.width_m}, {"wheelbase_m", p.geometry.wheelbase_m}};
  return j.dump(2) + "\n";
}

}  // namespace cogdrive::sim
