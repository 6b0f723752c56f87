#include "cogdrive/planner/problem.h"

#include <algorithm>
#include <cmath>

#include "cogdrive/map/lane_graph.h"

namespace cogdrive::planner {

namespace {
bool Fail(std::string* why, const std::string& msg) {
  if (why) *why = msg;
  return false;
}
bool Finite(const Polyline& line) {
  return std::all_of(line.begin(), line.end(), [](Vec2 p) { return IsFinite(p); });
}
}  // namespace

namespace {

// `line` moved by d metres along its left normal (per-point normal of the neighbouring chord).
Polyline OffsetLeft(const Polyline& line, double d) {
  Polyline out;
  for (size_t i = 0; i < line.size(); ++i) {
    const Vec2 dir = line[std::min(i + 1, line.size() - 1)] - line[i > 0 ? i - 1 : 0];
    const double n = Norm(dir);
    out.push_back(n > 1e-9 ? line[i] + (d / n) * Vec2{-dir.y, dir.x} : line[i]);
  }
  return out;
}

}  // namespace

bool CrossableMark(const std::string& mark_type) {
  return mark_type == "NONE" || mark_type == "DASHED_WHITE" || mark_type == "DASHED_YELLOW" ||
         mark_type == "DOUBLE_DASH_WHITE" || mark_type == "DOUBLE_DASH_YELLOW";
}

std::optional<Corridor> CorridorFromRoute(const LaneGraph& graph,
                                          const std::vector<int64_t>& route,
                                          double intersection_widening_m,
                                          double crossable_widening_m) {
  if (route.empty()) return std::nullopt;
  Corridor c;
  auto append = [](Polyline* out, const Polyline& in) {
    for (const Vec2& p : in)
      if (out->empty() || Distance(out->back(), p) > 1e-6) out->push_back(p);
  };
  // Outside junctions: a boundary a driver may cross (a neighbour beyond, a crossable mark).
  auto crossable = [&](const std::string& mark, const std::optional<int64_t>& neighbour) {
    return neighbour.has_value() && CrossableMark(mark) ? crossable_widening_m : 0.0;
  };
  for (int64_t id : route) {
    const LaneSegment* lane = graph.Find(id);
    if (!lane) return std::nullopt;
    const double wl = lane->is_intersection ? intersection_widening_m : crossable(lane->left_mark_type, lane->left_neighbor);
    const double wr = lane->is_intersection ? intersection_widening_m : crossable(lane->right_mark_type, lane->right_neighbor);
    append(&c.left_boundary, wl > 0 ? OffsetLeft(lane->left_boundary, wl) : lane->left_boundary);
    append(&c.right_boundary, wr > 0 ? OffsetLeft(lane->right_boundary, -wr) : lane->right_boundary);
  }
  c.centerline = graph.RouteCenterline(route);
  if (c.centerline.size() < 2 || c.left_boundary.size() < 2 || c.right_boundary.size() < 2)
    return std::nullopt;
  return c;
}

bool PlanningProblem::IsValid(std::string* why) const {
  if (!std::isfinite(ego.x) || !std::isfinite(ego.y) || !std::isfinite(ego.v) ||
      !std::isfinite(ego.heading) || !std::isfinite(ego.acceleration) ||
      !std::isfinite(ego.steering))
    return Fail(why, "ego: non-finite state");
  if (corridor.centerline.size() < 2 || !Finite(corridor.centerline))
    return Fail(why, "corridor.centerline: needs >= 2 finite points");
  if (corridor.left_boundary.size() < 2 || !Finite(corridor.left_boundary) ||
      corridor.right_boundary.size() < 2 || !Finite(corridor.right_boundary))
    return Fail(why, "corridor.left_boundary/right_boundary: need >= 2 finite points");
  if (!(desired_speed_mps >= 0) || !std::isfinite(desired_speed_mps))
    return Fail(why, "desired_speed_mps: must be finite and >= 0");
  std::string forecast_why;
  if (!forecast.IsValid(&forecast_why)) return Fail(why, "forecast." + forecast_why);
  if (!ego_forecast.IsValid(&forecast_why)) return Fail(why, "ego_forecast." + forecast_why);
  return true;
}

ForecastState EgoForecast::Mean(double t_s, const std::vector<int>& subset) const {
  ForecastState m;
  m.heading = 0.0;
  double total = 0.0, hx = 0.0, hy = 0.0;
  const int K = static_cast<int>(modes.size());
  auto add = [&](int k) {
    const ForecastState s = InterpolateSteps(modes[k], dt_s, t_s);
    const double p = probabilities[k];
    total += p;
    m.x += p * s.x;
    m.y += p * s.y;
    hx += p * std::cos(s.heading);
    hy += p * std::sin(s.heading);
    m.cov_xx += p * s.cov_xx;
    m.cov_xy += p * s.cov_xy;
    m.cov_yy += p * s.cov_yy;
  };
  if (subset.empty()) {
    for (int k = 0; k < K; ++k) add(k);
  } else {
    for (int k : subset)
      if (k >= 0 && k < K) add(k);
  }
  if (total <= 0.0) return modes.empty() ? m : modes[0].front();
  m.x /= total;
  m.y /= total;
  m.cov_xx /= total;
  m.cov_xy /= total;
  m.cov_yy /= total;
  m.heading = std::atan2(hy, hx);
  return m;
}

bool EgoForecast::IsValid(std::string* why) const {
  if (modes.empty()) return true;
  if (!(dt_s > 0) || !std::isfinite(dt_s)) return Fail(why, "dt_s: must be finite and > 0");
  if (probabilities.size() != modes.size())
    return Fail(why, "probabilities: one per mode expected (" + std::to_string(modes.size()) +
                         " modes, " + std::to_string(probabilities.size()) + " probabilities)");
  double sum = 0.0;
  for (double p : probabilities) {
    if (!(p >= 0) || !std::isfinite(p)) return Fail(why, "probabilities: must be finite and >= 0");
    sum += p;
  }
  if (std::abs(sum - 1.0) > 1e-6) return Fail(why, "probabilities: must sum to 1 (within 1e-6)");
  const size_t T = modes[0].size();
  for (size_t k = 0; k < modes.size(); ++k) {
    if (modes[k].empty() || modes[k].size() != T)
      return Fail(why, "modes[" + std::to_string(k) + "]: every mode needs the same T > 0 steps");
    for (const ForecastState& s : modes[k])
      if (!std::isfinite(s.x) || !std::isfinite(s.y) || !std::isfinite(s.heading) ||
          !std::isfinite(s.cov_xx) || !std::isfinite(s.cov_xy) || !std::isfinite(s.cov_yy) ||
          s.cov_xx < 0 || s.cov_yy < 0 || s.cov_xx * s.cov_yy - s.cov_xy * s.cov_xy < -1e-9)
        return Fail(why, "modes[" + std::to_string(k) +
                             "]: states must be finite with positive semidefinite covariances");
  }
  return true;
}

EgoForecast TakeEgoForecast(JointForecast* forecast, const std::string& ego_id) {
  EgoForecast ego;
  auto& agents = forecast->agents;
  auto it = std::find_if(agents.begin(), agents.end(),
                         [&](const AgentForecastTrack& a) { return a.id == ego_id; });
  if (it == agents.end()) return ego;
  ego.dt_s = forecast->dt_s;
  ego.probabilities = forecast->mode_probabilities;
  ego.modes = std::move(it->modes);
  agents.erase(it);
  return ego;
}

}  // namespace cogdrive::planner
