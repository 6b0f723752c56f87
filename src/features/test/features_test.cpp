// Features against hand-computed values on tiny scenes.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <set>

#include "cogdrive/core/error.h"
#include "cogdrive/features/scene_features.h"
#include "cogdrive/map/map.h"

namespace cogdrive::features {
namespace {

// A track moving with constant velocity (vx, vy) from (x0, y0), heading along the velocity.
Track Straight(const std::string& id, double x0, double y0, double vx, double vy, int steps, double dt) {
  Track t;
  t.id = id;
  t.type = ObjectType::kVehicle;
  for (int k = 0; k < steps; ++k) {
    AgentState s;
    s.valid = true;
    s.x = x0 + vx * k * dt;
    s.y = y0 + vy * k * dt;
    s.heading = std::atan2(vy, vx);
    s.vx = vx;
    s.vy = vy;
    t.states.push_back(s);
  }
  return t;
}

Scenario Scene(std::vector<Track> tracks, int steps, int observed) {
  Scenario s;
  s.id = "tiny";
  s.num_timesteps = steps;
  s.num_observed = observed;
  s.focal_track_id = tracks.front().id;
  s.tracks = std::move(tracks);
  for (auto& t : s.tracks) t.category = TrackCategory::kScored;
  s.tracks.front().category = TrackCategory::kFocal;
  return s;
}

FeatureOptions Small() {
  FeatureOptions o;
  o.history_steps = 10;
  o.future_steps = 40;
  o.num_neighbors = 2;
  return o;
}

TEST(RelativePose, HandComputed) {
  // j at (3, 4) heading +90 deg, seen from i at the origin heading 0.
  auto r = RelativePose({{0, 0}, 0.0}, {{3, 4}, kPi / 2});
  EXPECT_NEAR(r[0], 1.0, 1e-6);   // sin dtheta
  EXPECT_NEAR(r[1], 0.0, 1e-6);   // cos dtheta
  EXPECT_NEAR(r[2], 0.8, 1e-6);   // sin beta = 4 / 5
  EXPECT_NEAR(r[3], 0.6, 1e-6);   // cos beta = 3 / 5
  EXPECT_NEAR(r[4], 5.0, 1e-6);
  // i at (1, 1) heading north; j 2 m further north heading west: straight ahead, turned left.
  r = RelativePose({{1, 1}, kPi / 2}, {{1, 3}, kPi});
  EXPECT_NEAR(r[0], 1.0, 1e-6);
  EXPECT_NEAR(r[1], 0.0, 1e-6);
  EXPECT_NEAR(r[2], 0.0, 1e-6);
  EXPECT_NEAR(r[3], 1.0, 1e-6);
  EXPECT_NEAR(r[4], 2.0, 1e-6);
  // j behind-right of i, same heading: beta = -135 deg.
  r = RelativePose({{0, 0}, 0.0}, {{-1, -1}, 0.0});
  EXPECT_NEAR(std::atan2(r[2], r[3]), -3 * kPi / 4, 1e-6);
}

TEST(SceneFeatures, AgentHistoryInOwnFrame) {
  // Focal drives north at 2 m/s and is at (10, 5) at the current step 9 (dt 0.1 s).
  Scenario s = Scene({Straight("a", 10, 5 - 9 * 0.2, 0, 2, 50, 0.1)}, 50, 10);
  auto f = ExtractSceneFeatures(s, 9, Small());
  ASSERT_EQ(f.num_agents, 1);
  EXPECT_NEAR(f.agent_poses[0].position.x, 10.0, 1e-9);
  EXPECT_NEAR(f.agent_poses[0].heading, kPi / 2, 1e-9);
  const float* now = &f.agent_history[f.AgentStepOffset(0, 9)];
  const float* prev = &f.agent_history[f.AgentStepOffset(0, 8)];
  const float* first = &f.agent_history[f.AgentStepOffset(0, 0)];
  EXPECT_NEAR(now[kHistX], 0.0, 1e-5);
  EXPECT_NEAR(now[kHistY], 0.0, 1e-5);
  EXPECT_NEAR(now[kHistDx], 0.2, 1e-5);  // 0.2 m forward per step, in the agent's frame
  EXPECT_NEAR(now[kHistDy], 0.0, 1e-5);
  EXPECT_NEAR(now[kHistCos], 1.0, 1e-6);
  EXPECT_NEAR(now[kHistSin], 0.0, 1e-6);
  EXPECT_NEAR(now[kHistVx], 2.0, 1e-5);  // forward speed
  EXPECT_NEAR(now[kHistVy], 0.0, 1e-5);
  EXPECT_EQ(now[kHistValid], 1.0f);
  EXPECT_NEAR(prev[kHistX], -0.2, 1e-5);  // one step behind
  EXPECT_NEAR(first[kHistX], -1.8, 1e-5);
  EXPECT_EQ(first[kHistDx], 0.0f);  // no step before the scene start
  // Target: 1 s later the agent is 2 m ahead in its frame, heading unchanged.
  EXPECT_NEAR(f.future[f.FutureOffset(0, 9) * 3 + 0], 2.0, 1e-5);
  EXPECT_NEAR(f.future[f.FutureOffset(0, 9) * 3 + 1], 0.0, 1e-5);
  EXPECT_EQ(f.future_valid[f.FutureOffset(0, 39)], 1);
}

TEST(SceneFeatures, MissingHistoryIsPaddedInvalid) {
  Scenario s = Scene({Straight("a", 0, 0, 1, 0, 20, 0.1)}, 20, 5);
  s.tracks[0].states[2].valid = false;
  auto f = ExtractSceneFeatures(s, 4, Small());  // steps -5..4: the first five do not exist
  for (int k = 0; k < 5; ++k) EXPECT_EQ(f.agent_history[f.AgentStepOffset(0, k) + kHistValid], 0.0f);
  EXPECT_EQ(f.agent_history[f.AgentStepOffset(0, 7) + kHistValid], 0.0f);  // step 2
  EXPECT_EQ(f.agent_history[f.AgentStepOffset(0, 8) + kHistDx], 0.0f);     // step 3 after a gap
  EXPECT_NEAR(f.agent_history[f.AgentStepOffset(0, 9) + kHistDx], 0.1, 1e-6);
}

TEST(SceneFeatures, LaneSegmentsCutAndInOwnFrame) {
  auto map = std::make_shared<Map>();
  LaneSegment lane;
  lane.id = 7;
  lane.centerline = {{0, 0}, {0, 30}};  // 30 m northbound -> two 15 m pieces
  map->lane_segments.push_back(lane);
  Scenario s = Scene({Straight("a", 0, 0, 1, 0, 20, 0.1)}, 20, 10);
  s.map = map;
  FeatureOptions o = Small();
  o.lane_points = 4;
  auto f = ExtractSceneFeatures(s, 9, o);
  ASSERT_EQ(f.num_lanes, 2);
  // The nearer piece (centroid (0, 7.5)) first.
  EXPECT_NEAR(f.lane_poses[0].position.y, 7.5, 1e-9);
  EXPECT_NEAR(f.lane_poses[1].position.y, 22.5, 1e-9);
  EXPECT_NEAR(f.lane_poses[0].heading, kPi / 2, 1e-9);
  // Points at -7.5, -2.5, 2.5, 7.5 m along the lane's own x axis, tangent +x.
  const float expect_x[4] = {-7.5f, -2.5f, 2.5f, 7.5f};
  for (int k = 0; k < 4; ++k) {
    const float* p = &f.lane_features[f.LanePointOffset(0, k)];
    EXPECT_NEAR(p[kLaneX], expect_x[k], 1e-5);
    EXPECT_NEAR(p[kLaneY], 0.0, 1e-5);
    EXPECT_NEAR(p[kLaneTx], 1.0, 1e-6);
    EXPECT_NEAR(p[kLaneTy], 0.0, 1e-6);
  }
  // Edges of the focal: itself, then the lane pieces by distance (k = 2).
  EXPECT_EQ(f.edges_per_token, 3);
  EXPECT_EQ(f.edge_index[f.EdgeOffset(0, 0)], 0);
  EXPECT_EQ(f.edge_index[f.EdgeOffset(0, 1)], 1);
  EXPECT_EQ(f.edge_index[f.EdgeOffset(0, 2)], 2);
  // Focal (0.9, 0) heading east; lane piece 0 at (0, 7.5) heading north: dtheta = +90 deg.
  const float* r = &f.edge_rel[f.EdgeOffset(0, 1) * kNumRelChannels];
  EXPECT_NEAR(r[0], 1.0, 1e-6);
  EXPECT_NEAR(r[4], std::hypot(0.9, 7.5), 1e-5);
  EXPECT_NEAR(std::atan2(r[2], r[3]), std::atan2(7.5, -0.9), 1e-5);
}

TEST(SceneFeatures, NearestTokenEdgesAndPadding) {
  // Three agents on a line at x = 0, 1, 5: with k = 2 each token sees both others;
  // with k = 5 the missing edges are padded with -1.
  Scenario s = Scene({Straight("a", 0, 0, 1, 0, 20, 0.1), Straight("b", 5, 0, 1, 0, 20, 0.1),
                      Straight("c", 1, 0, 1, 0, 20, 0.1)},
                     20, 10);
  FeatureOptions o = Small();
  o.num_neighbors = 1;
  auto f = ExtractSceneFeatures(s, 9, o);
  ASSERT_EQ(f.num_agents, 3);
  EXPECT_EQ(f.agent_ids[1], "c");  // nearest first
  EXPECT_EQ(f.edge_index[f.EdgeOffset(2, 1)], 1);  // b's nearest is c
  o.num_neighbors = 5;
  f = ExtractSceneFeatures(s, 9, o);
  EXPECT_EQ(f.edges_per_token, 6);
  EXPECT_EQ(f.edge_index[f.EdgeOffset(0, 3)], -1);
  EXPECT_EQ(f.edge_rel[f.EdgeOffset(0, 3) * kNumRelChannels + 1], 0.0f);
}

// Focal drives east at v_focal from (-20, 0); the neighbour drives north at v_other from
// (0, -20), i.e. it starts on the focal's right, bearing -45 deg. After 4 s:
//  aggressive (10 vs 5 m/s): focal at (20, 0), neighbour at (0, 0): bearing 180 deg reached
//    clockwise, dtheta = -135 deg, side * dtheta = +3 pi / 4 -> +1;
//  yield (5 vs 10 m/s): focal at (0, 0), neighbour at (0, 20): bearing +90 deg reached
//    counter-clockwise, dtheta = +135 deg, side * dtheta = -3 pi / 4 -> -1.
TEST(SceneFeatures, InteractionModeLabelsYieldAndAggressive) {
  for (const bool aggressive : {true, false}) {
    const double vf = aggressive ? 10 : 5, vo = aggressive ? 5 : 10;
    // Positions at the current step 9 are the ones stated above.
    Scenario s = Scene({Straight("focal", -20 - 9 * 0.1 * vf, 0, vf, 0, 50, 0.1),
                        Straight("other", 0, -20 - 9 * 0.1 * vo, 0, vo, 50, 0.1)},
                       50, 10);
    auto f = ExtractSceneFeatures(s, 9, Small());
    ASSERT_EQ(f.neighbor_index.size(), 1u) << aggressive;
    EXPECT_EQ(f.neighbor_index[0], 1);
    EXPECT_EQ(f.neighbor_mode[0], aggressive ? 1 : -1);
    EXPECT_EQ(f.neighbor_side[0], -1.0f);
    const auto labels = ComputeInteractionLabels(s, Small().interaction);
    EXPECT_NEAR(labels[0].cumulative_bearing_change_rad, (aggressive ? 1 : -1) * 3 * kPi / 4, 1e-6);
  }
}

// A road east along y = 0: lane 0 (x 0..30) -> lane 1 (30..60) -> fork into lane 2 (straight,
// 60..90) and lane 3 (a left turn to (70, 10)); lane 9 runs back west along y = 3.5.
std::shared_ptr<Map> ForkMap() {
  auto map = std::make_shared<Map>();
  auto add = [&](int64_t id, Polyline line, std::vector<int64_t> successors) {
    LaneSegment lane;
    lane.id = id;
    lane.centerline = std::move(line);
    lane.successors = std::move(successors);
    map->lane_segments.push_back(lane);
  };
  add(0, {{0, 0}, {30, 0}}, {1});
  add(1, {{30, 0}, {60, 0}}, {2, 3});
  add(2, {{60, 0}, {90, 0}}, {});
  add(3, {{60, 0}, {70, 10}}, {});
  add(9, {{60, 3.5}, {0, 3.5}}, {});
  return map;
}

// Source lanes of an agent's edges (self excluded).
std::multiset<int64_t> EdgeLanes(const SceneFeatures& f, int agent) {
  std::multiset<int64_t> lanes;
  for (int e = 1; e < f.edges_per_token; ++e) {
    const int j = f.edge_index[f.EdgeOffset(agent, e)];
    if (j >= f.num_agents) lanes.insert(f.lane_ids[j - f.num_agents]);
  }
  return lanes;
}

TEST(SceneFeatures, RouteLaneNeighborsFollowSuccessorsAhead) {
  FeatureOptions o = Small();
  o.num_neighbors = 6;
  // Focal at (5, 0) heading east at 5 m/s: reach 30 m + 6 s * 5 m/s = 60 m along the route.
  // 15 m pieces starting within it: lane 0 at 0 and 10 m, lane 1 at 25 and 40 m, the first
  // pieces of lanes 2 and 3 at 55 m (lane 2's second one starts at 70 m: too far).
  Scenario s = Scene({Straight("a", 0.5, 0, 5, 0, 20, 0.1)}, 20, 10);
  s.map = ForkMap();
  auto nearest = ExtractSceneFeatures(s, 9, o);
  EXPECT_EQ(EdgeLanes(nearest, 0).count(9), 3u);  // without routes: the opposite lane is near
  o.route_lane_neighbors = 6;
  auto routed = ExtractSceneFeatures(s, 9, o);
  EXPECT_EQ(EdgeLanes(routed, 0), (std::multiset<int64_t>{0, 0, 1, 1, 2, 3}));
  // Lane tokens keep their k nearest tokens.
  for (int t = routed.num_agents; t < routed.num_tokens(); ++t)
    for (int e = 0; e < routed.edges_per_token; ++e)
      EXPECT_EQ(routed.edge_index[routed.EdgeOffset(t, e)], nearest.edge_index[nearest.EdgeOffset(t, e)]);

  // Stopped: reach 30 m, route pieces at 0, 10 and 25 m (lanes 0, 0, 1). The 3 nearest tokens
  // are two of them and lane 9's nearest piece; lane 1's piece is added, then the next
  // nearest fill up the 6: lane 9's next two pieces.
  Scenario stopped = Scene({Straight("a", 5, 0, 0, 0, 20, 0.1)}, 20, 10);
  stopped.map = ForkMap();
  EXPECT_EQ(EdgeLanes(ExtractSceneFeatures(stopped, 9, o), 0), (std::multiset<int64_t>{0, 0, 1, 9, 9, 9}));

  o.route_lane_neighbors = 7;
  EXPECT_THROW(ExtractSceneFeatures(s, 9, o), ConfigError);
}

TEST(SceneFeatures, InvalidOptionNamesTheKey) {
  Scenario s = Scene({Straight("a", 0, 0, 1, 0, 20, 0.1)}, 20, 10);
  FeatureOptions o = Small();
  o.lane_points = 1;
  try {
    ExtractSceneFeatures(s, 9, o);
    FAIL() << "expected ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("lane_points"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ExtractSceneFeatures(s, 25, Small()), Error);
}

}  // namespace
}  // namespace cogdrive::features
