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

std::optional<Corridor> CorridorFromRoute(const LaneGraph& graph,
                                          const std::vector<int64_t>& route,
                                          double intersection_widening_m) {
  if (route.empty()) return std::nullopt;
  Corridor c;
  auto append = [](Polyline* out, const Polyline& in) {
    for (const Vec2& p : in)
      if (out->empty() || Distance(out->back(), p) > 1e-6) out->push_back(p);
  };
  for (int64_t id : route) {
    const LaneSegment* lane = graph.Find(id);
    if (!lane) return std::nullopt;
    const double w = lane->is_intersection ? intersection_widening_m : 0.0;
    append(&c.left_boundary, w > 0 ? OffsetLeft(lane->left_boundary, w) : lane->left_boundary);
    append(&c.right_boundary, w > 0 ? OffsetLeft(lane->right_boundary, -w) : lane->right_boundary);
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
  return true;
}

}  // namespace cogdrive::planner
