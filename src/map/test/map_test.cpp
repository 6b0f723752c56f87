// Polyline, midpoint line and lane-graph tests on small hand-drawn maps.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "cogdrive/map/drivable_surface.h"
#include "cogdrive/map/lane_graph.h"
#include "cogdrive/map/map.h"
#include "cogdrive/map/polyline.h"

namespace cogdrive {
namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();

TEST(Polyline, LengthInterpolateAndHeading) {
  // An L: (0,0) -> (3,0) -> (3,4); length 7.
  const Polyline l{{0, 0}, {3, 0}, {3, 4}};
  EXPECT_DOUBLE_EQ(Length(l), 7.0);
  const auto cum = CumulativeLength(l);
  ASSERT_EQ(cum.size(), 3u);
  EXPECT_DOUBLE_EQ(cum[1], 3.0);
  const Vec2 p = Interpolate(l, 5.0);
  EXPECT_DOUBLE_EQ(p.x, 3.0);
  EXPECT_DOUBLE_EQ(p.y, 2.0);
  EXPECT_DOUBLE_EQ(Interpolate(l, -1.0).x, 0.0);   // clamped
  EXPECT_DOUBLE_EQ(Interpolate(l, 99.0).y, 4.0);   // clamped
  EXPECT_NEAR(HeadingAt(l, 1.0), 0.0, 1e-12);
  EXPECT_NEAR(HeadingAt(l, 6.0), kPi / 2, 1e-12);
}

TEST(Polyline, ResampleIsEvenInArcLength) {
  const Polyline l{{0, 0}, {1, 0}, {10, 0}};
  const Polyline r = Resample(l, 5);
  ASSERT_EQ(r.size(), 5u);
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(r[i].x, 2.5 * i, 1e-12);
  EXPECT_EQ(ResampleBySpacing(l, 2.0).size(), 6u);  // 0,2,4,6,8,10
  const Polyline degenerate = Resample(Polyline{{1, 1}}, 3);
  ASSERT_EQ(degenerate.size(), 3u);
  EXPECT_DOUBLE_EQ(degenerate[2].x, 1.0);
}

TEST(Polyline, ProjectGivesSignedLateralAndArcLength) {
  const Polyline l{{0, 0}, {10, 0}};
  const Projection left = Project(l, {4, 2});
  EXPECT_DOUBLE_EQ(left.s, 4.0);
  EXPECT_DOUBLE_EQ(left.lateral, 2.0);   // left of +x is +y
  EXPECT_DOUBLE_EQ(left.distance, 2.0);
  const Projection right = Project(l, {6, -3});
  EXPECT_DOUBLE_EQ(right.lateral, -3.0);
  const Projection beyond = Project(l, {13, 4});
  EXPECT_DOUBLE_EQ(beyond.s, 10.0);
  EXPECT_DOUBLE_EQ(beyond.distance, 5.0);
}

TEST(Polyline, IndexedProjectionEqualsProjectWithinBitForBit) {
  // A path that comes back near itself, with a repeated vertex (a zero-length segment).
  Polyline line;
  for (int i = 0; i <= 40; ++i) line.push_back({0.7 * i, 3.0 * std::sin(0.3 * i)});
  line.push_back(line.back());
  for (int i = 40; i >= 0; --i) line.push_back({0.7 * i, 2.0 + 3.0 * std::sin(0.3 * i)});
  const IndexedPolyline indexed(line);
  EXPECT_EQ(indexed.length(), ProjectWithin(line, line.back(), -1e300, 1e300).s);
  int checked = 0;
  for (int i = 0; i < 200; ++i) {
    const Vec2 p{-3.0 + 0.17 * i, -5.0 + 0.061 * i};
    for (double lo : {-kInfinity, -5.0, 0.0, 10.0, 27.9, 60.0, 200.0})
      for (double width : {0.0, 1.0, 40.0, kInfinity}) {
        const Projection a = ProjectWithin(line, p, lo, lo + width), b = indexed.ProjectWithin(p, lo, lo + width);
        ASSERT_EQ(a.distance, b.distance) << i << " " << lo << " " << width;
        if (!std::isfinite(a.distance)) continue;
        ASSERT_EQ(a.s, b.s);
        ASSERT_EQ(a.lateral, b.lateral);
        ASSERT_EQ(a.segment, b.segment);
        ASSERT_EQ(a.point.x, b.point.x);
        ++checked;
      }
    const Projection a = Project(line, p), b = indexed.Project(p);
    ASSERT_EQ(a.s, b.s);
    ASSERT_EQ(a.segment, b.segment);
  }
  EXPECT_GT(checked, 3000);
  // Fewer than two points: as ProjectWithin.
  const Polyline one = {{1.0, 2.0}};
  EXPECT_EQ(IndexedPolyline(one).Project({4.0, 6.0}).distance, 5.0);
}

TEST(DrivableSurface, OneLaneAcrossASegmentJoinButNotTwoLanesSideBySide) {
  // Lane 1 (x 0..20) continues as lane 2 (x 20..40), y in [-2, 2]; lane 3 beside them, y in
  // [2, 6], x 0..40. No drivable areas: the lanes are the surface.
  Map map;
  auto lane = [](int64_t id, double x0, double x1, double y_right) {
    LaneSegment l;
    l.id = id;
    l.left_boundary = {{x0, y_right + 4.0}, {x1, y_right + 4.0}};
    l.right_boundary = {{x0, y_right}, {x1, y_right}};
    return l;
  };
  map.lane_segments = {lane(1, 0, 20, -2), lane(2, 20, 40, -2), lane(3, 0, 40, 2)};
  map.lane_segments[0].successors = {2};
  map.lane_segments[1].predecessors = {1};
  const DrivableSurface surface(&map);
  auto box = [](double x, double y) {  // a 4.8 x 1.9 box's corners
    return std::vector<Vec2>{{x + 2.4, y + 0.95}, {x - 2.4, y + 0.95}, {x - 2.4, y - 0.95}, {x + 2.4, y - 0.95}};
  };
  EXPECT_TRUE(surface.WithinOneLane(box(10, 0), 0.0));   // inside lane 1
  EXPECT_TRUE(surface.WithinOneLane(box(20, 0), 0.0));   // across the join of 1 and 2
  EXPECT_FALSE(surface.WithinOneLane(box(10, 2), 0.0));  // straddling lanes 1 and 3
  EXPECT_TRUE(surface.WithinOneLane(box(10, 1.2), 0.3)); // 0.15 m over the line: tolerated
  EXPECT_FALSE(surface.WithinOneLane(box(50, 0), 0.0));  // off every lane
  EXPECT_TRUE(surface.Contains({10, 2}, 0.0));
  EXPECT_TRUE(DrivableSurface(nullptr).WithinOneLane(box(0, 0), 0.0));  // no lanes: no verdict
}

TEST(Map, MidpointLineMatchesTheOfficialDefinition) {
  // Left boundary with 2 points, right with 3 unevenly spaced: both resampled to 3 points
  // evenly in arc length, then averaged (av2 compute_midpoint_line).
  const Polyline left{{0, 2}, {10, 2}};
  const Polyline right{{0, 0}, {8, 0}, {10, 0}};
  const Polyline mid = MidpointLine(left, right, 3);
  ASSERT_EQ(mid.size(), 3u);
  EXPECT_NEAR(mid[1].x, 5.0, 1e-12);
  EXPECT_NEAR(mid[1].y, 1.0, 1e-12);
  EXPECT_NEAR(mid[2].x, 10.0, 1e-12);
}

LaneSegment Lane(int64_t id, Polyline centerline, std::vector<int64_t> successors) {
  LaneSegment s;
  s.id = id;
  s.centerline = std::move(centerline);
  s.successors = std::move(successors);
  return s;
}

// Three lanes: A (0,0)->(10,0) forks into B (straight, to (20,0)) and C (turning left, to
// (18,8)); D runs the other way on y = 3.5.
std::shared_ptr<Map> ForkMap() {
  auto map = std::make_shared<Map>();
  map->lane_segments.push_back(Lane(1, {{0, 0}, {10, 0}}, {3, 2, 999}));  // 999: not in map
  map->lane_segments.push_back(Lane(2, {{10, 0}, {20, 0}}, {}));
  map->lane_segments.push_back(Lane(3, {{10, 0}, {15, 2}, {18, 8}}, {}));
  map->lane_segments.push_back(Lane(4, {{20, 3.5}, {0, 3.5}}, {}));
  map->lane_segments[1].predecessors = {1};
  return map;
}

TEST(LaneGraph, NearestLanesByDistanceAndHeading) {
  LaneGraph graph(ForkMap(), 4.0);
  auto near = graph.NearestLanes({5, 1.0}, 5.0);
  ASSERT_EQ(near.size(), 2u);
  EXPECT_EQ(near[0].lane_id, 1);
  EXPECT_NEAR(near[0].distance, 1.0, 1e-12);
  EXPECT_NEAR(near[0].s, 5.0, 1e-12);
  EXPECT_EQ(near[1].lane_id, 4);
  // Heading west: the oncoming lane 4 (2.5 m away) beats lane 1 (1 m away, wrong way).
  auto west = graph.NearestLane({5, 1.0}, 5.0, kPi);
  ASSERT_TRUE(west);
  EXPECT_EQ(west->lane_id, 4);
  EXPECT_FALSE(graph.NearestLane({100, 100}, 5.0));
}

TEST(LaneGraph, SuccessorsSkipLanesAbsentFromTheMap) {
  LaneGraph graph(ForkMap());
  EXPECT_EQ(graph.Successors(1), (std::vector<int64_t>{3, 2}));
  EXPECT_EQ(graph.Predecessors(2), (std::vector<int64_t>{1}));
  EXPECT_TRUE(graph.Successors(12345).empty());
}

TEST(LaneGraph, RoutesFollowTheStraightestSuccessor) {
  LaneGraph graph(ForkMap());
  EXPECT_EQ(graph.RouteAlongSuccessors(1, 15.0), (std::vector<int64_t>{1, 2}));
  EXPECT_EQ(graph.RouteAlongSuccessors(1, 5.0), (std::vector<int64_t>{1}));
  const auto all = graph.AllRoutes(1, 15.0);
  ASSERT_EQ(all.size(), 2u);
  const Polyline path = graph.RouteCenterline({1, 2});
  ASSERT_EQ(path.size(), 3u);  // the shared joint point appears once
  EXPECT_DOUBLE_EQ(Length(path), 20.0);
}

// A junction entry: lane 10 ends at (10, 0), where a left turn (11), a straight lane (12)
// and a right turn (13) start. The driven path, sampled every 0.5 m (10 Hz at 5 m/s), enters
// 1.6 m left of lane 10 and turns right: its first metres lie nearer the left turn.
std::shared_ptr<Map> JunctionEntryMap() {
  auto map = std::make_shared<Map>();
  map->lane_segments.push_back(Lane(10, {{-20, 0}, {10, 0}}, {11, 12, 13}));
  map->lane_segments.push_back(Lane(11, {{10, 0}, {14, 1}, {17, 4}, {19, 10}, {20, 25}}, {}));
  map->lane_segments.push_back(Lane(12, {{10, 0}, {40, 0}}, {}));
  map->lane_segments.push_back(Lane(13, {{10, 0}, {14, -1}, {17, -4}, {19, -10}, {20, -25}}, {}));
  return map;
}
const Polyline kOffsetRightTurn = ResampleBySpacing(
    {{6, 1.6}, {10, 1.6}, {12, 1.1}, {13.5, 0.0}, {15, -1.6}, {17, -4}, {19, -10}, {20, -25}}, 0.5);

TEST(LaneGraph, RouteAlongPathFollowsWhereThePathGoesNotItsFirstMetre) {
  LaneGraph graph(JunctionEntryMap());
  // The first 10 points (5 m) lie nearer the left turn; the path's next 15 m decide.
  EXPECT_EQ(graph.RouteAlongPath(10, kOffsetRightTurn, 40.0, 25.0), (std::vector<int64_t>{10, 13}));
  // Without a path: the straightest.
  EXPECT_EQ(graph.RouteAlongSuccessors(10, 40.0, 25.0), (std::vector<int64_t>{10, 12}));
}

TEST(LaneGraph, LaneAlongPathPicksTheConnectorThePathTakes) {
  LaneGraph graph(JunctionEntryMap());
  // Just past the entry, 1.5 m left: the nearest lane (by distance and heading) is not the
  // right turn ...
  const Vec2 p{10.5, 1.5};
  const auto nearest = graph.NearestLane(p, 5.0, 0.0);
  ASSERT_TRUE(nearest);
  EXPECT_NE(nearest->lane_id, 13);
  EXPECT_NE(graph.RouteAlongSuccessors(nearest->lane_id, 20.0, nearest->s).back(), 13);
  // ... the path from there turns right.
  Polyline path;
  for (const Vec2& q : kOffsetRightTurn)
    if (q.x >= p.x) path.push_back(q);
  const auto along = graph.LaneAlongPath(p, 5.0, 0.0, path);
  ASSERT_TRUE(along);
  EXPECT_TRUE(along->lane_id == 10 || along->lane_id == 13);  // lane 10 ends 0.5 m behind
  const auto route = graph.RouteAlongPath(along->lane_id, path, 20.0, along->s);
  EXPECT_EQ(route.back(), 13);
  // No lane within 1 rad of the heading: none.
  EXPECT_FALSE(graph.LaneAlongPath(p, 5.0, kPi, path));
}

}  // namespace
}  // namespace cogdrive
