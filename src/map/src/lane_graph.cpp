#include "cogdrive/map/lane_graph.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <unordered_set>

#include "cogdrive/core/error.h"

namespace cogdrive {

LaneGraph::LaneGraph(std::shared_ptr<const Map> map, double cell_size_m)
    : map_(std::move(map)), cell_size_m_(cell_size_m) {
  COGDRIVE_CHECK(map_ != nullptr, "LaneGraph needs a map");
  COGDRIVE_CHECK(cell_size_m_ > 0, "cell size must be positive");
  const auto& lanes = map_->lane_segments;
  cumulative_.reserve(lanes.size());
  for (int li = 0; li < static_cast<int>(lanes.size()); ++li) {
    index_of_.emplace(lanes[li].id, li);
    const Polyline& c = lanes[li].centerline;
    cumulative_.push_back(CumulativeLength(c));
    for (int k = 0; k + 1 < static_cast<int>(c.size()); ++k) {
      // Register the segment in every cell its bounding box touches.
      const int x0 = static_cast<int>(std::floor(std::min(c[k].x, c[k + 1].x) / cell_size_m_));
      const int x1 = static_cast<int>(std::floor(std::max(c[k].x, c[k + 1].x) / cell_size_m_));
      const int y0 = static_cast<int>(std::floor(std::min(c[k].y, c[k + 1].y) / cell_size_m_));
      const int y1 = static_cast<int>(std::floor(std::max(c[k].y, c[k + 1].y) / cell_size_m_));
      for (int cx = x0; cx <= x1; ++cx)
        for (int cy = y0; cy <= y1; ++cy) grid_[CellKey(cx, cy)].push_back({li, k});
    }
  }
}

int64_t LaneGraph::CellKey(int cx, int cy) const {
  // Both cell indices as 32-bit patterns side by side (no shift of a negative value).
  return static_cast<int64_t>((static_cast<uint64_t>(static_cast<uint32_t>(cx)) << 32) |
                              static_cast<uint32_t>(cy));
}

std::optional<int> LaneGraph::IndexOf(int64_t lane_id) const {
  auto it = index_of_.find(lane_id);
  if (it == index_of_.end()) return std::nullopt;
  return it->second;
}

const LaneSegment* LaneGraph::Find(int64_t lane_id) const {
  auto i = IndexOf(lane_id);
  return i ? &map_->lane_segments[*i] : nullptr;
}

std::vector<LaneMatch> LaneGraph::NearestLanes(Vec2 p, double radius_m,
                                               std::optional<double> heading,
                                               double heading_weight_m_per_rad) const {
  std::vector<LaneMatch> matches;
  if (!IsFinite(p) || !(radius_m >= 0)) return matches;
  std::unordered_set<int> candidates;
  const int x0 = static_cast<int>(std::floor((p.x - radius_m) / cell_size_m_));
  const int x1 = static_cast<int>(std::floor((p.x + radius_m) / cell_size_m_));
  const int y0 = static_cast<int>(std::floor((p.y - radius_m) / cell_size_m_));
  const int y1 = static_cast<int>(std::floor((p.y + radius_m) / cell_size_m_));
  for (int cx = x0; cx <= x1; ++cx)
    for (int cy = y0; cy <= y1; ++cy) {
      auto it = grid_.find(CellKey(cx, cy));
      if (it == grid_.end()) continue;
      for (const auto& e : it->second) candidates.insert(e.lane_index);
    }
  for (int li : candidates) {
    const LaneSegment& lane = map_->lane_segments[li];
    const Projection proj = Project(lane.centerline, p);
    if (proj.distance > radius_m) continue;
    LaneMatch m;
    m.lane_id = lane.id;
    m.lane_index = li;
    m.distance = proj.distance;
    m.s = proj.s;
    m.lateral = proj.lateral;
    if (heading) m.heading_error = WrapAngle(*heading - HeadingAt(lane.centerline, proj.s));
    matches.push_back(m);
  }
  auto score = [&](const LaneMatch& m) {
    return m.distance + (heading ? heading_weight_m_per_rad * std::abs(m.heading_error) : 0.0);
  };
  std::sort(matches.begin(), matches.end(), [&](const LaneMatch& a, const LaneMatch& b) {
    const double sa = score(a), sb = score(b);
    return sa != sb ? sa < sb : a.lane_id < b.lane_id;
  });
  return matches;
}

std::optional<LaneMatch> LaneGraph::NearestLane(Vec2 p, double radius_m,
                                                std::optional<double> heading) const {
  auto matches = NearestLanes(p, radius_m, heading);
  if (matches.empty()) return std::nullopt;
  return matches.front();
}

// How much of a driven path (m) decides a lane at a fork or a junction entry
// (RouteAlongPath, LaneAlongPath).
constexpr double kPathLookAheadM = 15.0;

std::optional<LaneMatch> LaneGraph::LaneAlongPath(Vec2 p, double radius_m, double heading,
                                                  const Polyline& path) const {
  std::optional<LaneMatch> best;
  double best_score = 0.0;
  for (const LaneMatch& m : NearestLanes(p, radius_m, heading)) {
    if (std::abs(m.heading_error) > 1.0) continue;
    if (path.size() < 2) return m;
    const Polyline line = RouteCenterline(RouteAlongPath(m.lane_id, path, kPathLookAheadM + 5.0, m.s));
    double score = 0.0, along = 0.0;
    int count = 0;
    for (size_t i = 0; i < path.size() && along <= kPathLookAheadM; ++i) {
      if (i > 0) along += Distance(path[i], path[i - 1]);
      score += Project(line, path[i]).distance;
      ++count;
    }
    score /= count;
    if (!best || score < best_score - 1e-9) {  // ties keep NearestLanes' order
      best = m;
      best_score = score;
    }
  }
  return best;
}

std::vector<int64_t> LaneGraph::Successors(int64_t lane_id) const {
  std::vector<int64_t> out;
  if (const LaneSegment* lane = Find(lane_id))
    for (int64_t s : lane->successors)
      if (index_of_.count(s)) out.push_back(s);
  return out;
}

std::vector<int64_t> LaneGraph::Predecessors(int64_t lane_id) const {
  std::vector<int64_t> out;
  if (const LaneSegment* lane = Find(lane_id))
    for (int64_t s : lane->predecessors)
      if (index_of_.count(s)) out.push_back(s);
  return out;
}

namespace {
double LaneLength(const std::vector<double>& cum) { return cum.empty() ? 0.0 : cum.back(); }
}  // namespace

std::vector<int64_t> LaneGraph::RouteAlongSuccessors(int64_t lane_id, double min_length_m,
                                                     double start_s) const {
  return RouteAlongPath(lane_id, {}, min_length_m, start_s);  // no path: the straightest
}

std::vector<int64_t> LaneGraph::RouteAlongPath(int64_t lane_id, const Polyline& path,
                                               double min_length_m, double start_s) const {
  std::vector<int64_t> route;
  auto index = IndexOf(lane_id);
  if (!index) return route;
  std::unordered_set<int64_t> visited;
  double covered = LaneLength(cumulative_[*index]) - start_s;
  route.push_back(lane_id);
  visited.insert(lane_id);
  size_t next_point = 0;  // path points before this one lie on the route so far
  while (covered < min_length_m) {
    const LaneSegment& lane = map_->lane_segments[*IndexOf(route.back())];
    const double lane_length = Length(lane.centerline);
    // The path's points beyond this lane's end, up to kPathLookAheadM of path length: a
    // successor is judged by where the path goes, not by its first metre (there every
    // successor starts at the same point, and a path offset to one side picked the lane on
    // that side; 08a8b0c9's AV, 1.6 m left of its lane, was routed left where it turned right).
    std::vector<Vec2> beyond;
    std::vector<double> beyond_s;  // path length from the first beyond point, m
    for (size_t i = next_point; i < path.size(); ++i) {
      const Projection pr = Project(lane.centerline, path[i]);
      if (pr.s >= lane_length - 1e-6) {
        const double s = beyond.empty() ? 0.0 : beyond_s.back() + Distance(path[i], beyond.back());
        if (s > kPathLookAheadM) break;
        beyond.push_back(path[i]);
        beyond_s.push_back(s);
      } else if (beyond.empty()) {
        next_point = i + 1;
      }
    }
    const double end_heading = HeadingAt(lane.centerline, lane_length);
    std::optional<int64_t> best;
    double best_score = 0.0;
    for (int64_t succ : Successors(lane.id)) {
      if (visited.count(succ)) continue;
      const LaneSegment* next = Find(succ);
      double score = 0.0;
      if (!beyond.empty()) {
        // Mean distance of the points within the successor's own length (at least the first).
        const double reach = std::max(Length(next->centerline), 3.0);
        int count = 0;
        for (size_t i = 0; i < beyond.size() && (i == 0 || beyond_s[i] <= reach); ++i, ++count)
          score += Project(next->centerline, beyond[i]).distance;
        score /= static_cast<double>(count);
      } else {
        score = std::abs(WrapAngle(HeadingAt(next->centerline, 0.0) - end_heading));
      }
      if (!best || score < best_score || (score == best_score && succ < *best)) {
        best = succ;
        best_score = score;
      }
    }
    if (!best) break;
    route.push_back(*best);
    visited.insert(*best);
    covered += LaneLength(cumulative_[*IndexOf(*best)]);
  }
  return route;
}

std::vector<std::vector<int64_t>> LaneGraph::AllRoutes(int64_t lane_id, double min_length_m,
                                                       int max_routes, double start_s) const {
  std::vector<std::vector<int64_t>> routes;
  auto index = IndexOf(lane_id);
  if (!index) return routes;
  std::vector<int64_t> path{lane_id};
  // Depth-first over successors; a route ends when long enough or at a dead end.
  std::function<void(double)> visit = [&](double covered) {
    if (static_cast<int>(routes.size()) >= max_routes) return;
    std::vector<int64_t> next;
    if (covered < min_length_m)
      for (int64_t s : Successors(path.back()))
        if (std::find(path.begin(), path.end(), s) == path.end()) next.push_back(s);
    if (next.empty()) {
      routes.push_back(path);
      return;
    }
    for (int64_t s : next) {
      path.push_back(s);
      visit(covered + LaneLength(cumulative_[*IndexOf(s)]));
      path.pop_back();
    }
  };
  visit(LaneLength(cumulative_[*index]) - start_s);
  return routes;
}

Polyline LaneGraph::RouteCenterline(const std::vector<int64_t>& route) const {
  Polyline out;
  for (int64_t id : route) {
    const LaneSegment* lane = Find(id);
    if (!lane) continue;
    for (const Vec2& p : lane->centerline) {
      if (!out.empty() && Distance(out.back(), p) < 1e-6) continue;
      out.push_back(p);
    }
  }
  return out;
}

}  // namespace cogdrive
