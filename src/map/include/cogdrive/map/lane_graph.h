// cogdrive/map/lane_graph.h — queries over a Map: nearest lanes (uniform-grid spatial index
// over centreline segments), successor routes, projection onto lanes.
//
// Frame and units: the map frame, metres, radians.
//
// Example:
//   LaneGraph graph(scenario.map);
//   auto near = graph.NearestLanes({x, y}, /*radius_m=*/5.0);
//   if (!near.empty()) {
//     std::vector<int64_t> route = graph.RouteAlongSuccessors(near[0].lane_id, 200.0);
//     Polyline path = graph.RouteCenterline(route);
//   }
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <unordered_map>
#include <vector>

#include "cogdrive/map/map.h"
#include "cogdrive/map/polyline.h"

namespace cogdrive {

struct LaneMatch {
  int64_t lane_id = 0;
  int lane_index = 0;        // index into Map::lane_segments
  double distance = 0.0;     // from the query point to the centreline, metres
  double s = 0.0;            // arc length of the projection on the centreline
  double lateral = 0.0;      // + left of the lane direction
  double heading_error = 0.0;  // query heading minus lane heading, wrapped (0 without heading)
};

class LaneGraph {
 public:
  // The map must outlive the graph. cell_size_m: spatial-index cell edge.
  explicit LaneGraph(std::shared_ptr<const Map> map, double cell_size_m = 10.0);

  const Map& map() const { return *map_; }
  // Index into map().lane_segments, or std::nullopt when the id is not in the map.
  std::optional<int> IndexOf(int64_t lane_id) const;
  const LaneSegment* Find(int64_t lane_id) const;

  // Lanes whose centreline passes within radius_m of p, closest first. When `heading` is
  // given, lanes are ranked by distance + heading_weight_m_per_rad * |heading error|.
  std::vector<LaneMatch> NearestLanes(Vec2 p, double radius_m,
                                      std::optional<double> heading = std::nullopt,
                                      double heading_weight_m_per_rad = 2.0) const;
  // The single best lane within radius_m, or std::nullopt.
  std::optional<LaneMatch> NearestLane(Vec2 p, double radius_m,
                                       std::optional<double> heading = std::nullopt) const;

  // The lane `path` (a driven path from p onwards, map frame) starts on: of the lanes within
  // radius_m whose direction is within 1 rad of `heading`, the one whose route along the
  // path (RouteAlongPath) stays closest on average to the path's first 15 m. Where lanes
  // overlap (the connectors of a junction entry all start at one point), the nearest one can
  // be the wrong turn; the path decides. std::nullopt when no lane qualifies.
  std::optional<LaneMatch> LaneAlongPath(Vec2 p, double radius_m, double heading,
                                         const Polyline& path) const;

  // Successors (present in the map) of a lane.
  std::vector<int64_t> Successors(int64_t lane_id) const;
  std::vector<int64_t> Predecessors(int64_t lane_id) const;

  // A route starting at lane_id that follows successors until it covers at least
  // min_length_m (measured from start_s on the first lane) or no successor exists. At a
  // fork it takes the successor whose initial heading deviates least (the "straightest").
  std::vector<int64_t> RouteAlongSuccessors(int64_t lane_id, double min_length_m,
                                            double start_s = 0.0) const;
  // Like RouteAlongSuccessors, but at a fork it takes the successor that `path` (a driven
  // or intended path, map frame) follows: the one closest on average to the path's points
  // beyond the current lane's end (those within 15 m of path, and within the successor's
  // length); the straightest once the path ends.
  // How a mission route is matched to the lanes a logged driver took (nuPlan gives its
  // planners the expert's route the same way).
  std::vector<int64_t> RouteAlongPath(int64_t lane_id, const Polyline& path, double min_length_m,
                                      double start_s = 0.0) const;
  // Every route from lane_id by depth-first search over successors up to min_length_m,
  // at most max_routes of them (used for multimodal lane-following).
  std::vector<std::vector<int64_t>> AllRoutes(int64_t lane_id, double min_length_m,
                                              int max_routes = 16, double start_s = 0.0) const;
  // Concatenated centrelines of a route (duplicate joint points removed).
  Polyline RouteCenterline(const std::vector<int64_t>& route) const;

 private:
  struct CellEntry {
    int lane_index;
    int segment;
  };
  int64_t CellKey(int cx, int cy) const;

  std::shared_ptr<const Map> map_;
  double cell_size_m_;
  std::unordered_map<int64_t, int> index_of_;
  std::unordered_map<int64_t, std::vector<CellEntry>> grid_;
  std::vector<std::vector<double>> cumulative_;  // per lane: centreline arc lengths
};

}  // namespace cogdrive
