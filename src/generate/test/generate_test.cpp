#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <functional>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"
#include "cogdrive/generate/generator.h"
#include "cogdrive/generate/scene_origin.h"
#include "cogdrive/generate/sumo_net.h"
#include "cogdrive/generate/sumo_run.h"
#include "cogdrive/io/interaction.h"
#include "cogdrive/io/interaction_export.h"
#include "cogdrive/io/shard.h"
#include "cogdrive/map/lane_graph.h"
#include "test_cli.h"

#include "test_errors.h"

namespace cogdrive::generate {
namespace {

namespace fs = std::filesystem;

// A fresh folder under /tmp/cogdrive_generate_test_<pid>/, removed (with the parent once
// empty) when the test ends.
class TempDir {
 public:
  explicit TempDir(const std::string& name)
      : parent_(fs::temp_directory_path() / ("cogdrive_generate_test_" + std::to_string(::getpid()))),
        dir_(parent_ / name) {
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(dir_, ec);
    fs::remove(parent_, ec);  // fails (kept) while other folders are in it
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::string str() const { return dir_.string(); }
  operator std::string() const { return str(); }

 private:
  fs::path parent_, dir_;
};

TEST(SumoNet, ReadsLanesBoundariesSuccessorsAndNeighbours) {
  const TempDir dir("net");
  Rng rng(7);
  const Network net = BuildNetwork(LayoutKind::kMultiLane, rng, dir);
  const SumoNet sumo = ReadSumoNet(net.net_path);
  const Map& map = *sumo.map;
  ASSERT_TRUE(sumo.lane_ids.count("A_B_0"));
  ASSERT_TRUE(sumo.lane_ids.count("A_B_1"));
  LaneGraph graph(sumo.map);
  const LaneSegment* right = graph.Find(sumo.lane_ids.at("A_B_0"));
  const LaneSegment* left = graph.Find(sumo.lane_ids.at("A_B_1"));
  ASSERT_TRUE(right && left);
  // The lanes' `speed` (m/s): the edge's limit, drawn in [16.7, 30.6] for this layout.
  ASSERT_TRUE(right->speed_limit_mps && left->speed_limit_mps);
  EXPECT_GE(*right->speed_limit_mps, 16.7);
  EXPECT_LE(*right->speed_limit_mps, 30.6);
  EXPECT_DOUBLE_EQ(*left->speed_limit_mps, *right->speed_limit_mps);
  EXPECT_EQ(right->left_neighbor, left->id);  // SUMO index 0 is the rightmost lane
  EXPECT_EQ(left->right_neighbor, right->id);
  EXPECT_FALSE(right->right_neighbor.has_value());
  // Boundaries are the centreline offset by half the lane width, left on the left.
  const Vec2 mid = Interpolate(right->centerline, Length(right->centerline) / 2);
  const Projection pl = Project(right->centerline, Interpolate(right->left_boundary, Length(right->left_boundary) / 2));
  const Projection pr = Project(right->centerline, Interpolate(right->right_boundary, Length(right->right_boundary) / 2));
  EXPECT_GT(pl.lateral, 1.4);
  EXPECT_LT(pl.lateral, 1.9);
  EXPECT_NEAR(pl.lateral, -pr.lateral, 1e-6);
  EXPECT_LT(Distance(mid, pl.point), 3.0);
  // A_B_0 continues through the internal junction lane to B_C_0.
  ASSERT_EQ(right->successors.size(), 1u);
  const LaneSegment* via = graph.Find(right->successors[0]);
  ASSERT_NE(via, nullptr);
  EXPECT_TRUE(via->is_intersection);
  ASSERT_EQ(via->successors.size(), 1u);
  EXPECT_EQ(via->successors[0], sumo.lane_ids.at("B_C_0"));
  EXPECT_EQ(via->predecessors, std::vector<int64_t>{right->id});
  // The right lane of B_C ends (lane drop): it has no successor.
  EXPECT_TRUE(graph.Find(sumo.lane_ids.at("B_C_0"))->successors.empty());
  int internal = 0;
  for (const auto& lane : map.lane_segments) internal += lane.is_intersection;
  EXPECT_GT(internal, 0);
}

TEST(SumoNet, IntersectionHasTurningPaths) {
  const TempDir dir("star");
  Rng rng(3);
  const Network net = BuildNetwork(LayoutKind::kFourWayPriority, rng, dir);
  const SumoNet sumo = ReadSumoNet(net.net_path);
  LaneGraph graph(sumo.map);
  // From the lanes of arm A0 the internal lanes lead to the three other arms (no U-turns).
  std::vector<std::vector<int64_t>> routes;
  // Lane 0 is the sidewalk (crossings need sidewalks), which is not in the map.
  EXPECT_FALSE(sumo.lane_ids.count("A0_C_0"));
  EXPECT_EQ(sumo.map->crossings.size(), 4u);  // one zebra crossing per arm
  for (const char* lane : {"A0_C_1", "A0_C_2"})
    if (sumo.lane_ids.count(lane))
      for (auto& r : graph.AllRoutes(sumo.lane_ids.at(lane), 200.0)) routes.push_back(r);
  std::set<std::string> exits;
  for (const auto& route : routes)
    for (int64_t id : route)
      for (const auto& [name, lane] : sumo.lane_ids)
        if (lane == id && name.rfind("C_A", 0) == 0) exits.insert(name.substr(0, 4));
  EXPECT_EQ(exits, (std::set<std::string>{"C_A1", "C_A2", "C_A3"}));
}

// Overlap of two boxes shrunk by `margin` (separating axes), written independently of the
// generator's check.
bool Overlap(const AgentState& a, const Track& ta, const AgentState& b, const Track& tb, double margin) {
  auto corners = [&](const AgentState& s, const Track& t) {
    const Pose2 pose{s.position(), s.heading};
    const double l = *t.length_m / 2 - margin, w = *t.width_m / 2 - margin;
    return std::vector<Vec2>{pose.ToParent({l, w}), pose.ToParent({-l, w}), pose.ToParent({-l, -w}),
                             pose.ToParent({l, -w})};
  };
  const auto ca = corners(a, ta), cb = corners(b, tb);
  for (const auto* poly : {&ca, &cb})
    for (int k = 0; k < 4; ++k) {
      const Vec2 e = (*poly)[(k + 1) % 4] - (*poly)[k];
      const Vec2 axis{-e.y, e.x};
      double amin = 1e18, amax = -1e18, bmin = 1e18, bmax = -1e18;
      for (Vec2 p : ca) amin = std::min(amin, Dot(p, axis)), amax = std::max(amax, Dot(p, axis));
      for (Vec2 p : cb) bmin = std::min(bmin, Dot(p, axis)), bmax = std::max(bmax, Dot(p, axis));
      if (amax < bmin || bmax < amin) return false;
    }
  return true;
}

GenerateOptions SmallOptions(const std::string& out) {
  GenerateOptions o;
  o.out_dir = out;
  o.sim_duration_s = 50.0;
  o.warmup_s = 12.0;
  o.window_stride_s = 4.0;
  o.rare_share = 0.3;
  o.progress = false;
  return o;
}

// Plausibility of every generated scene of one simulation per layout.
TEST(Generate, ScenesArePlausibleOnEveryLayout) {
  const TempDir dir("plausible");
  const GenerateOptions o = SmallOptions(dir);
  double max_speed = 0, max_accel = 0, max_yaw_rate = 0, max_heading_error = 0, max_off_lane = 0;
  int scenes_total = 0, collisions = 0;
  for (LayoutKind layout : AllLayoutKinds()) {
    GenerateOptions one = o;
    one.layouts = {layout};
    TaskStats stats;
    const std::vector<Scenario> scenes = RunTask(one, 0, &stats);
    EXPECT_EQ(stats.windows, WindowsPerTask(one));
    EXPECT_FALSE(scenes.empty()) << ToString(layout) << ": " << stats.windows << " windows, "
                                 << stats.rejected_overlap << " rejected for overlaps, " << stats.agents << " agents";
    for (const Scenario& s : scenes) {
      ++scenes_total;
      SCOPED_TRACE(s.id);
      EXPECT_EQ(s.num_timesteps, 110);
      EXPECT_EQ(s.num_observed, 50);
      EXPECT_EQ(s.tags.at("layout"), ToString(layout));
      const Track* focal = s.Focal();
      ASSERT_NE(focal, nullptr);
      EXPECT_EQ(focal->NumValid(), s.num_timesteps);
      EXPECT_FALSE(s.interaction_labels.empty());
      for (const auto& l : s.interaction_labels) {
        EXPECT_TRUE(l.mode >= -1 && l.mode <= 1);
        EXPECT_NE(s.FindTrack(l.neighbor_id), nullptr);
      }
      LaneGraph graph(s.map);
      for (const Track& t : s.tracks) {
        if (t.type == ObjectType::kPedestrian) continue;  // sidewalks are not in the map
        for (int k = 0; k < s.num_timesteps; ++k) {
          const AgentState& a = t.states[k];
          if (!a.valid) continue;
          const double speed = std::hypot(a.vx, a.vy);
          max_speed = std::max(max_speed, speed);
          if (speed > 2.0)
            max_heading_error = std::max(max_heading_error, std::abs(WrapAngle(std::atan2(a.vy, a.vx) - a.heading)));
          const auto lane = graph.NearestLane(a.position(), 10.0);
          max_off_lane = std::max(max_off_lane, lane ? lane->distance : 10.0);
          if (k + 1 < s.num_timesteps && t.states[k + 1].valid) {
            const AgentState& b = t.states[k + 1];
            const double acc = std::hypot(b.vx - a.vx, b.vy - a.vy) / s.dt_s;
            max_accel = std::max(max_accel, acc);
            max_yaw_rate = std::max(max_yaw_rate, std::abs(WrapAngle(b.heading - a.heading)) / s.dt_s);
          }
        }
      }
      // No overlapping boxes unless a rare-behaviour collision is flagged (none is requested
      // here, so none may occur).
      bool overlap = false;
      for (size_t i = 0; i < s.tracks.size() && !overlap; ++i)
        for (size_t j = i + 1; j < s.tracks.size() && !overlap; ++j)
          for (int k = 0; k < s.num_timesteps && !overlap; ++k)
            overlap = s.tracks[i].states[k].valid && s.tracks[j].states[k].valid &&
                      Overlap(s.tracks[i].states[k], s.tracks[i], s.tracks[j].states[k], s.tracks[j], 0.25);
      if (overlap) {
        ++collisions;
        EXPECT_EQ(s.tags.at("collision"), "1");
        EXPECT_NE(s.tags.at("rare"), "none");
      }
    }
  }
  // Bounds: SUMO's limits (speed limit 33.3 m/s x speed factor <= 1.3, emergency braking
  // 9 m/s^2) plus the smoothing of headings over +-0.3 s and the box-centre shift.
  EXPECT_LT(max_speed, 45.0);
  EXPECT_LT(max_accel, 12.0);
  EXPECT_LT(max_yaw_rate, 2.5);
  EXPECT_LT(max_heading_error, 0.5);
  EXPECT_LT(max_off_lane, 2.5);
  std::printf("plausibility over %d scenes: speed %.1f m/s, accel %.1f m/s^2, yaw rate %.2f rad/s, "
              "heading-vs-motion %.2f rad, off-lane %.2f m, %d collisions\n",
              scenes_total, max_speed, max_accel, max_yaw_rate, max_heading_error, max_off_lane, collisions);
}

// Also: the layout quotas and the rare share are met exactly (12 scenes over 3 layouts at
// rare_share 0.25: 4 per layout, 1 rare each).
TEST(Generate, SameSeedGivesByteIdenticalShardsWhateverTheThreads) {
  std::vector<std::vector<uint8_t>> shards;
  for (int threads : {1, 2}) {
    const TempDir dir("det" + std::to_string(threads));
    GenerateOptions o = SmallOptions(dir);
    o.layouts = {LayoutKind::kTPriority, LayoutKind::kRoundabout, LayoutKind::kHighwayMerge};
    o.num_scenes = 12;
    o.rare_share = 0.25;
    o.num_threads = threads;
    const GenerateSummary summary = Generate(o);
    EXPECT_EQ(summary.num_scenes, 12);
    ASSERT_EQ(summary.shard_paths.size(), 1u);
    EXPECT_EQ(summary.layouts, (std::map<std::string, int>{{"highway_merge", 4}, {"roundabout", 4}, {"t_priority", 4}}));
    EXPECT_EQ(summary.rare.at("none"), 9);
    shards.push_back(ReadFileBytes(summary.shard_paths[0]));
    const auto scenes = io::ReadShard(summary.shard_paths[0]);  // reads back and validates
    EXPECT_EQ(scenes.size(), 12u);
    std::map<std::string, int> rare_per_layout;
    for (const auto& s : scenes) rare_per_layout[s.tags.at("layout")] += s.tags.at("rare") != "none";
    EXPECT_EQ(rare_per_layout, (std::map<std::string, int>{{"highway_merge", 1}, {"roundabout", 1}, {"t_priority", 1}}));
    EXPECT_FALSE(fs::exists(o.out_dir + "/.work"));
  }
  EXPECT_EQ(shards[0], shards[1]);
}

// Quotas by hand: 2000 scenes over 8 layouts at 10 % rare, 1 % collisions: 250 per layout, 25
// rare each (of which 2 or 3 collisions, 20 in all). 13 over 3 at 15 %: 5/4/4 scenes; the
// cumulative rare counts round(0.15 * {5, 9, 13}) = 1, 1, 2 give 1/0/1 rare, 2 in all.
TEST(Generate, LayoutQuotasAreUniformAndHitTheSharesExactly) {
  GenerateOptions o;
  o.num_scenes = 2000;
  o.rare_share = 0.1;
  o.collision_share = 0.01;
  int rare = 0, collisions = 0;
  for (const SceneCounts& q : LayoutQuotas(o)) {
    EXPECT_EQ(q.Total(), 250);
    EXPECT_EQ(q.collision + q.rare, 25);
    EXPECT_TRUE(q.collision == 2 || q.collision == 3);
    rare += q.collision + q.rare;
    collisions += q.collision;
  }
  EXPECT_EQ(rare, 200);
  EXPECT_EQ(collisions, 20);
  o.num_scenes = 13;
  o.rare_share = 0.15;
  o.collision_share = 0;
  o.layouts = {LayoutKind::kRoundabout, LayoutKind::kTRightBeforeLeft, LayoutKind::kMultiLane};
  const auto q = LayoutQuotas(o);
  ASSERT_EQ(q.size(), 3u);
  EXPECT_EQ((std::vector<int>{q[0].Total(), q[1].Total(), q[2].Total()}), (std::vector<int>{5, 4, 4}));
  EXPECT_EQ((std::vector<int>{q[0].rare, q[1].rare, q[2].rare}), (std::vector<int>{1, 0, 1}));
}

TEST(Generate, MissingSumoIsAClearError) {
  const TempDir dir("missing");
  GenerateOptions o = SmallOptions(dir);
  o.sumo_binary = "cogdrive-test-no-such-sumo";
  try {
    Generate(o);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cogdrive-test-no-such-sumo not found on PATH: install the Debian package sumo"),
              std::string::npos)
        << e.what();
  }
}

TEST(Generate, FailedSumoRunShowsStderrAndRemovesPartialOutput) {
  const TempDir temp("fail");
  const std::string dir = temp;
  std::ofstream(dir + "/bad.net.xml") << "<net><edge id=\"e\"><lane id=\"e_0\" index=\"0\" shape=\"nonsense\"/></edge></net>\n";
  std::ofstream(dir + "/r.rou.xml") << "<routes/>\n";
  SumoRunOptions run;
  run.net_file = dir + "/bad.net.xml";
  run.route_file = dir + "/r.rou.xml";
  run.fcd_file = dir + "/fcd.xml";
  run.log_file = dir + "/sumo.log";
  run.end_s = 5;
  std::ofstream(run.fcd_file) << "<fcd-export>";  // a stale partial output
  try {
    RunSumo(run);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("sumo exited with status"), std::string::npos) << msg;
    EXPECT_NE(msg.find("Error"), std::string::npos) << msg;  // SUMO's own message
  }
  EXPECT_FALSE(fs::exists(run.fcd_file));
}


bool AnyOverlap(const Scenario& s, double margin) {
  for (size_t i = 0; i < s.tracks.size(); ++i)
    for (size_t j = i + 1; j < s.tracks.size(); ++j)
      for (int k = 0; k < s.num_timesteps; ++k)
        if (s.tracks[i].states[k].valid && s.tracks[j].states[k].valid &&
            Overlap(s.tracks[i].states[k], s.tracks[i], s.tracks[j].states[k], s.tracks[j], margin))
          return true;
  return false;
}

// A junction with zebra crossings: SUMO persons become pedestrian tracks that walk (< 3 m/s;
// SUMO's 1.39 m/s x speed factor <= 1.4 = 1.95 m/s, plus smoothing) and use the crossings.
TEST(Generate, PedestriansWalkOverTheCrossings) {
  const TempDir dir("peds");
  GenerateOptions o = SmallOptions(dir);
  o.sim_duration_s = 90;  // persons walk 5-30 m to the junction first
  o.layouts = {LayoutKind::kFourWayRightBeforeLeft};
  const std::vector<Scenario> scenes = RunTask(o, 0);
  ASSERT_FALSE(scenes.empty());
  EXPECT_EQ(scenes[0].map->crossings.size(), 4u);
  std::set<std::string> pedestrians, on_crossing;
  double max_speed = 0;
  for (const Scenario& s : scenes)
    for (const Track& t : s.tracks) {
      if (t.type != ObjectType::kPedestrian) continue;
      pedestrians.insert(t.id);
      for (const AgentState& a : t.states) {
        if (!a.valid) continue;
        max_speed = std::max(max_speed, std::hypot(a.vx, a.vy));
        for (const Crossing& c : s.map->crossings) {
          const Polyline poly = c.Polygon();  // convex quadrilateral: same side of every edge
          int sign = 0;
          bool inside = true;
          for (size_t e = 0; e < poly.size() && inside; ++e) {
            const Vec2 u = poly[(e + 1) % poly.size()] - poly[e], v = a.position() - poly[e];
            const int side = u.x * v.y - u.y * v.x > 0 ? 1 : -1;
            inside = sign == 0 || side == sign;
            sign = side;
          }
          if (inside) on_crossing.insert(t.id);
        }
      }
    }
  EXPECT_GE(pedestrians.size(), 3u);
  EXPECT_GE(on_crossing.size(), 1u);
  EXPECT_GT(max_speed, 0.5);
  EXPECT_LT(max_speed, 3.0);
  std::printf("%zu pedestrians (%zu on a crossing), max speed %.2f m/s\n", pedestrians.size(), on_crossing.size(),
              max_speed);
}

// Requested collisions: drivers who ignore right of way collide; those scenes are flagged
// (and really overlap), every unflagged scene is overlap-free. Margins bracket the
// generator's 0.2 m: 0.1 m (larger boxes) must find the flagged overlap, 0.25 m must find
// none in unflagged scenes.
TEST(Generate, RequestedCollisionsAreFlaggedAndOthersDoNotOverlap) {
  const TempDir dir("collide");
  GenerateOptions o = SmallOptions(dir);
  o.sim_duration_s = 90;
  o.layouts = {LayoutKind::kFourWayPriority};
  o.rare_share = 0.3;
  o.collision_share = 0.1;  // 25 % of the drivers ignore right of way
  int flagged = 0, unflagged = 0;
  for (int task = 0; task < 4 && flagged == 0; ++task) {
    const std::vector<Scenario> scenes = RunTask(o, task);
    for (const Scenario& s : scenes) {
      SCOPED_TRACE(s.id);
      if (s.tags.at("collision") == "1") {
        ++flagged;
        EXPECT_TRUE(AnyOverlap(s, 0.1));
        EXPECT_NE(s.tags.at("rare"), "none");
        EXPECT_NE(s.FindTrack(s.tags.at("rare_agent")), nullptr);
      } else {
        ++unflagged;
        EXPECT_FALSE(AnyOverlap(s, 0.25));
      }
    }
    const SceneCounts counts = CountScenes(scenes);
    const auto chosen = SelectScenes(scenes, {1, 0, 2});
    EXPECT_EQ(static_cast<int>(chosen.size()), std::min(1, counts.collision) + std::min(2, counts.normal));
  }
  EXPECT_GT(flagged, 0);
  EXPECT_GT(unflagged, 0);
  std::printf("%d flagged collision scenes, %d unflagged\n", flagged, unflagged);
}

// Polyline distance both ways (max over the vertices of each of the distance to the other).
double LineDistance(const Polyline& a, const Polyline& b) {
  double d = 0;
  for (Vec2 p : a) d = std::max(d, Project(b, p).distance);
  for (Vec2 p : b) d = std::max(d, Project(a, p).distance);
  return d;
}

// Export -> our INTERACTION reader: the same tracks (values printed with %.3f: within
// 0.0005, checked at 0.0006), pedestrians as
// pedestrian/bicycle, the same lanes (ids, count, types, centrelines within 1 mm: written as
// centerline members with local_x/y %.4f) and every successor (from the snapped shared end
// nodes); lat/lon alone (local_x/y removed) give the same map within 1 mm.
TEST(InteractionExport, ReadsBackThroughOurReader) {
  const TempDir dir("export");
  GenerateOptions o = SmallOptions(dir);
  o.layouts = {LayoutKind::kFourWayPriority};
  std::vector<Scenario> scenes = RunTask(o, 0);
  ASSERT_GE(scenes.size(), 2u);
  scenes.resize(std::min<size_t>(scenes.size(), 4));
  const std::string csv = io::WriteInteractionScenario(dir.str() + "/out", "SUMO_test", scenes);
  std::vector<std::string> warnings;
  const std::vector<Scenario> back = io::ReadInteractionTracks(csv, {}, &warnings);
  EXPECT_TRUE(warnings.empty()) << warnings.front();
  ASSERT_EQ(back.size(), scenes.size());
  int pedestrians = 0, rows = 0;
  for (size_t c = 0; c < scenes.size(); ++c) {
    const Scenario& s = scenes[c];
    const Scenario& b = back[c];
    SCOPED_TRACE(s.id);
    EXPECT_EQ(b.num_timesteps, 40);
    EXPECT_EQ(b.num_observed, 10);
    EXPECT_EQ(b.focal_track_id, "1");
    const int start = s.num_observed - 10;
    // Expected ids: focal 1, then vehicles 2, 3, ... and pedestrians/cyclists P1, P2, ... in
    // scene order, tracks without a valid state in the case left out.
    std::vector<const Track*> order{s.Focal()};
    for (const Track& t : s.tracks)
      if (t.id != s.focal_track_id) order.push_back(&t);
    int vehicles = 0, peds = 0;
    size_t expected_tracks = 0;
    for (const Track* t : order) {
      bool any = false;
      for (int k = start; k < start + 40; ++k) any = any || t->states[k].valid;
      if (!any) continue;
      ++expected_tracks;
      const bool ped = t->type == ObjectType::kPedestrian || t->type == ObjectType::kCyclist;
      const std::string id = ped ? "P" + std::to_string(++peds) : std::to_string(++vehicles);
      const Track* r = b.FindTrack(id);
      ASSERT_NE(r, nullptr) << id;
      EXPECT_EQ(r->type, ped ? ObjectType::kPedestrian : t->type);
      if (!ped) {
        EXPECT_NEAR(*r->length_m, *t->length_m, 0.0006);
        EXPECT_NEAR(*r->width_m, *t->width_m, 0.0006);
      } else {
        ++pedestrians;
      }
      for (int k = 0; k < 40; ++k) {
        const AgentState &e = t->states[start + k], &a = r->states[k];
        ASSERT_EQ(a.valid, e.valid) << id << " step " << k;
        if (!e.valid) continue;
        ++rows;
        EXPECT_NEAR(a.x, e.x, 0.0006);
        EXPECT_NEAR(a.y, e.y, 0.0006);
        EXPECT_NEAR(a.vx, e.vx, 0.0006);
        EXPECT_NEAR(a.vy, e.vy, 0.0006);
        if (!ped) {
          EXPECT_NEAR(WrapAngle(a.heading - e.heading), 0.0, 0.0006);
        }
      }
    }
    EXPECT_EQ(b.tracks.size(), expected_tracks);
  }
  EXPECT_GT(pedestrians, 0);

  const Map& map = *scenes[0].map;
  const Map& got = *back[0].map;
  ASSERT_EQ(got.lane_segments.size(), map.lane_segments.size());
  EXPECT_EQ(got.crossings.size(), map.crossings.size());
  LaneGraph graph(back[0].map);
  double worst = 0;
  for (const LaneSegment& lane : map.lane_segments) {
    const LaneSegment* r = graph.Find(lane.id);
    ASSERT_NE(r, nullptr) << lane.id;
    worst = std::max(worst, LineDistance(lane.centerline, r->centerline));
    for (int64_t succ : lane.successors)
      EXPECT_NE(std::find(r->successors.begin(), r->successors.end(), succ), r->successors.end())
          << lane.id << " -> " << succ;
    EXPECT_EQ(r->lane_type, lane.lane_type);
  }
  EXPECT_LT(worst, 1e-3);

  // lat/lon only: drop the local_x/local_y tags, read again (the reader projects lat/lon).
  const std::string osm = dir.str() + "/out/maps/SUMO_test.osm";
  std::string text = ReadFileText(osm), stripped;
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);)
    if (line.find("k=\"local_") == std::string::npos) stripped += line + "\n";
  const std::string latlon = dir.str() + "/latlon.osm";
  std::ofstream(latlon) << stripped;
  const auto projected = io::ReadLanelet2Map(latlon);
  ASSERT_EQ(projected->lane_segments.size(), got.lane_segments.size());
  double worst_projection = 0;
  for (size_t i = 0; i < got.lane_segments.size(); ++i) {
    const auto &a = got.lane_segments[i].left_boundary, &p = projected->lane_segments[i].left_boundary;
    ASSERT_EQ(a.size(), p.size());
    for (size_t k = 0; k < a.size(); ++k) worst_projection = std::max(worst_projection, Distance(a[k], p[k]));
  }
  EXPECT_LT(worst_projection, 1e-3);
  std::printf("export: %d rows, %d pedestrian tracks; centrelines within %.3f m; lat/lon within %.2g m\n", rows,
              pedestrians, worst, worst_projection);
}


// ---- generation in parts -----------------------------------------------------------------

// A run for the split tests: 24 scenes over 2 layouts (12 each, 1 rare; at most 12 per task), shards
// of 5 scenes so that several are written (and removed again when a merge fails).
GenerateOptions PartsRun(const std::string& out) {
  GenerateOptions o = SmallOptions(out);
  o.layouts = {LayoutKind::kHighwayMerge, LayoutKind::kRoundabout};
  o.num_scenes = 24;
  o.rare_share = 0.1;  // as by default: rare drivers 15 %, so that most conflicts are normal
  o.scenes_per_shard = 5;
  o.num_threads = 2;
  return o;
}

GenerateOptions Part(GenerateOptions o, const std::string& out, int part, int parts, int tasks) {
  o.out_dir = out;
  o.part = part;
  o.parts = parts;
  o.part_tasks = tasks;
  return o;
}

// Every regular file under `dir`, by path relative to it.
std::map<std::string, std::vector<uint8_t>> FilesUnder(const std::string& dir) {
  std::map<std::string, std::vector<uint8_t>> files;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) files[fs::relative(e.path(), dir).string()] = ReadFileBytes(e.path().string());
  return files;
}

std::string ErrorOf(const std::function<void()>& f) { return testing::ErrorMessageOf<Error>(f); }

// The unsplit run, then parts 0..2 of the tasks it read, merged (given in another order):
// every file of the two folders is the same, byte for byte (shards, generate_config.json, the
// INTERACTION export), and so is the summary but for its wall time (`seconds`).
TEST(GenerateParts, ThreeMergedPartsEqualTheUnsplitRun) {
  const TempDir whole_dir("whole"), merged_dir("merged"), p0("p0"), p1("p1"), p2("p2");
  GenerateOptions o = PartsRun(whole_dir);
  o.export_interaction = true;
  const auto t0 = std::chrono::steady_clock::now();
  const GenerateSummary whole = Generate(o);
  const auto t1 = std::chrono::steady_clock::now();
  ASSERT_EQ(whole.num_scenes, 24);
  ASSERT_GE(whole.tasks_spanned, 3) << "every part should hold a task the selection reads";
  int tasks = 0;
  for (int part = 0; part < 3; ++part) {
    const GeneratePartSummary s = GeneratePart(Part(o, std::vector<std::string>{p0, p1, p2}[part], part, 3, whole.tasks_spanned));
    EXPECT_EQ(s.tasks_reused, 0);
    EXPECT_GT(s.offered.Total(), 0);
    tasks += s.tasks;
  }
  EXPECT_EQ(tasks, whole.tasks_spanned);
  const auto t2 = std::chrono::steady_clock::now();
  const GenerateSummary merged = MergeParts({p2, p0, p1}, merged_dir);
  const auto t3 = std::chrono::steady_clock::now();

  const auto expected = FilesUnder(whole_dir), got = FilesUnder(merged_dir);
  std::vector<std::string> names_expected, names_got;
  for (const auto& [name, bytes] : expected) names_expected.push_back(name);
  for (const auto& [name, bytes] : got) names_got.push_back(name);
  ASSERT_EQ(names_got, names_expected);
  int shards = 0, exported = 0;
  for (const auto& [name, bytes] : expected) {
    EXPECT_TRUE(got.at(name) == bytes) << name << " differs";
    shards += name.find(".cdshard") != std::string::npos;
    exported += name.rfind("interaction/", 0) == 0;
  }
  EXPECT_EQ(shards, 5);  // 24 scenes, 5 per shard
  EXPECT_GT(exported, 0);

  auto relative = [](const std::vector<std::string>& paths, const std::string& dir) {
    std::vector<std::string> out;
    for (const auto& p : paths) out.push_back(fs::relative(p, dir).string());
    return out;
  };
  EXPECT_EQ(relative(merged.shard_paths, merged_dir), relative(whole.shard_paths, whole_dir));
  EXPECT_EQ(merged.num_scenes, whole.num_scenes);
  EXPECT_EQ(merged.num_tasks, whole.num_tasks);
  EXPECT_EQ(merged.tasks_spanned, whole.tasks_spanned);
  EXPECT_EQ(merged.rejected_overlap_windows, whole.rejected_overlap_windows);
  EXPECT_EQ(merged.layouts, whole.layouts);
  EXPECT_EQ(merged.modes, whole.modes);
  EXPECT_EQ(merged.rare, whole.rare);
  EXPECT_EQ(merged.collisions, whole.collisions);
  EXPECT_EQ(merged.collisions_requested, whole.collisions_requested);
  EXPECT_EQ(merged.unrequested_collision_windows, whole.unrequested_collision_windows);
  EXPECT_EQ(merged.exported_maps, whole.exported_maps);
  auto s = [](auto a, auto b) { return std::chrono::duration<double>(b - a).count(); };
  std::printf("unsplit %.1f s (%d tasks read, %d spanned); 3 parts %.1f s; merge %.2f s; %zu files equal\n",
              s(t0, t1), whole.num_tasks, whole.tasks_spanned, s(t1, t2), s(t2, t3), expected.size());
}

// Parts that ran only task 0 (parts 1 and 2 ran none): the selection needs task 1 (a task
// gives at most 12 of the 24 scenes), so the merge fails, naming the tasks to rerun with, and
// leaves no shard behind (task 0's 12 scenes filled 2 shards of 5 before it failed).
TEST(GenerateParts, TooFewTasksIsAClearError) {
  const TempDir out("short_out"), p0("short0"), p1("short1"), p2("short2");
  const GenerateOptions o = PartsRun(out);
  const std::vector<std::string> dirs{p0, p1, p2};
  for (int part = 0; part < 3; ++part) {
    const GeneratePartSummary s = GeneratePart(Part(o, dirs[part], part, 3, 1));
    EXPECT_EQ(s.tasks, part == 0 ? 1 : 0);
    if (part == 0) {
      EXPECT_GE(s.offered.normal, 5) << "task 0 should fill a shard before the merge fails";
    }
  }
  const std::string error = ErrorOf([&] { MergeParts({p0, p1, p2}, out); });
  EXPECT_NE(error.find("generate --merge: the parts ran tasks 0..0; the selection needs task 1 and more: rerun the "
                       "parts with --tasks 4 (their finished tasks are reused), then merge again"),
            std::string::npos)
      << error;
  for (const auto& e : fs::recursive_directory_iterator(out.str()))
    EXPECT_NE(e.path().extension(), ".cdshard") << e.path();
  EXPECT_FALSE(fs::exists(out.str() + "/generate_config.json"));
}

// Refusals, each naming the part file and what differs. Parts 1 and 2 of 3 with --tasks 1 run
// no task (so this test simulates nothing).
TEST(GenerateParts, PartsOfDifferentRunsAreRefused) {
  const TempDir out("mixed_out"), a1("a1"), a2("a2"), b2("b2"), c1("c1");
  const GenerateOptions a = PartsRun(out);
  GenerateOptions b = a;
  b.seed = 2;
  GeneratePart(Part(a, a1, 1, 3, 1));
  GeneratePart(Part(a, a2, 2, 3, 1));
  GeneratePart(Part(b, b2, 2, 3, 1));
  GeneratePart(Part(a, c1, 1, 2, 1));
  const std::string a1_file = a1.str() + "/part.json";
  EXPECT_EQ(ErrorOf([&] { MergeParts({a1, b2}, out); }),
            b2.str() + "/part.json: run: differs from " + a1_file + "'s at run.seed (2 here, 1 there): parts of different runs");
  EXPECT_EQ(ErrorOf([&] { MergeParts({a1, c1}, out); }),
            c1.str() + "/part.json: parts: 2, but " + a1_file + " has 3: not one split run");
  EXPECT_EQ(ErrorOf([&] { MergeParts({a1, a2, a1}, out); }),
            a1_file + ": part: part 1 given twice (also " + a1.str() + ")");
  EXPECT_EQ(ErrorOf([&] { MergeParts({a2, a1}, out); }),
            "--merge: part 0 of 3 is missing (give the folders of parts 0..2)");
  EXPECT_EQ(ErrorOf([&] { MergeParts({a1, out}, out); }).rfind(out.str() + "/part.json: cannot open", 0), 0u);
  // A part of another run into the folder of this one.
  EXPECT_EQ(ErrorOf([&] { GeneratePart(Part(b, a2, 2, 3, 1)); }),
            a2.str() + "/part.json: run: the folder holds a part of another run: run.seed (2 here, 1 there); use "
                       "another --out for a new run");
}

// Part 1 of 3 over tasks 0..1 runs task 1; rerun over 0..4 it reuses task 1 (its files are
// not written again) and runs task 4 only.
TEST(GenerateParts, ARerunReusesFinishedTasks) {
  const TempDir out("rerun_out"), dir("rerun1");
  const GenerateOptions o = PartsRun(out);
  const GeneratePartSummary first = GeneratePart(Part(o, dir, 1, 3, 2));
  EXPECT_EQ(first.tasks, 1);
  EXPECT_EQ(first.tasks_reused, 0);
  const std::string task1 = dir.str() + "/task-00001.cdshard";
  const auto written = fs::last_write_time(task1);
  const std::vector<uint8_t> bytes = ReadFileBytes(task1);
  const GeneratePartSummary second = GeneratePart(Part(o, dir, 1, 3, 5));
  EXPECT_EQ(second.tasks, 2);
  EXPECT_EQ(second.tasks_reused, 1);
  EXPECT_EQ(fs::last_write_time(task1), written);
  EXPECT_EQ(ReadFileBytes(task1), bytes);
  EXPECT_TRUE(fs::exists(dir.str() + "/task-00004.json"));
  EXPECT_GE(second.offered.Total(), first.offered.Total());
  const GeneratePartSummary third = GeneratePart(Part(o, dir, 1, 3, 5));
  EXPECT_EQ(third.tasks_reused, 2);
  EXPECT_EQ(third.offered.Total(), second.offered.Total());
}

// The default task count by hand (DefaultPartTasks). Defaults, 2000 scenes over 8 layouts:
// windows from 15 s every 2 s while 11 s fit in 90 s: 33; s = 0.2 * 33 = 6.6 scenes per task
// (under the cap 30); q = 250 -> ceil(250 / 6.6) = 38 -> 8 * (ceil(1.5 * 38) + 3) = 480
// (the run read tasks 0..292). PartsRun: windows from 12 s every 4 s in 50 s: 7; s = 1.4;
// q = 12 -> 9 -> 2 * (14 + 3) = 34. 1 scene on 1 layout: s = min(cap 1, 6.6) = 1 -> 1 * (2 + 3).
TEST(GenerateParts, DefaultTaskCount) {
  GenerateOptions o;
  o.num_scenes = 2000;
  EXPECT_EQ(WindowsPerTask(o), 33);
  EXPECT_EQ(DefaultPartTasks(o), 480);
  EXPECT_EQ(WindowsPerTask(PartsRun("unused")), 7);
  EXPECT_EQ(DefaultPartTasks(PartsRun("unused")), 34);
  o.num_scenes = 1;
  o.layouts = {LayoutKind::kRoundabout};
  EXPECT_EQ(DefaultPartTasks(o), 5);
  EXPECT_EQ(MaxTasks(o), 120);
}

// The CLI's split-run flags: the merge reads the run from the parts, so run flags with
// --merge are refused, and --part/--tasks need --parts >= 2 (simulates nothing).
TEST(GenerateCli, SplitRunFlagsAreChecked) {
  if (std::string(COGDRIVE_CLI).empty()) GTEST_SKIP() << "module test binary: no CLI";
  const std::string out = cogdrive::testing::TempDir("generate_cli");
  std::string text;
  EXPECT_EQ(cogdrive::testing::RunCli("generate --merge " + out + "/p0 --scenes 5 --out " + out + "/m", &text), 1);
  EXPECT_NE(text.find("error: --merge: takes the run's options from the part folders: not with --scenes"),
            std::string::npos)
      << text;
  EXPECT_EQ(cogdrive::testing::RunCli("generate --tasks 5 --out " + out + "/p", &text), 1);
  EXPECT_NE(text.find("error: --parts: a split run needs --parts >= 2"), std::string::npos) << text;
  EXPECT_EQ(cogdrive::testing::RunCli("generate --merge " + out + "/none --out " + out + "/m", &text), 1);
  EXPECT_NE(text.find(out + "/none/part.json: cannot open"), std::string::npos) << text;
}

// A scene's origin (what `sim --agents sumo` rebuilds its simulation from): its tags and the
// run's generate_config.json beside its shard; fields an older file lacks take the defaults.
TEST(SceneOrigin, ReadsTagsAndTheRunConfigAndNamesWhatIsMissing) {
  const TempDir dir("origin");
  Scenario s;
  s.id = "t_rbl-5-3-7-v2";
  s.source_path = dir.str() + "/scenes-00000.cdshard#4";
  for (int k = 150; k < 260; ++k) s.timestamps_ns.push_back(static_cast<int64_t>(k) * 100000000);
  s.tags = {{"seed", "5"}, {"task", "3"}, {"layout", "t_rbl"}, {"timing", "av2"}};
  auto message = [&](const Scenario& scene) {
    try {
      GeneratedSceneOrigin(scene);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message(s).find(dir.str() + "/generate_config.json"), std::string::npos) << message(s);
  // An older run's file: no population, no max_neighbor_distance_m.
  WriteFileAtomic(dir.str() + "/generate_config.json",
                  R"({"seed": 5, "layouts": ["four_way_priority", "t_rbl"], "rare_share": 0.2, "histogram": {}})");
  const SceneOrigin origin = GeneratedSceneOrigin(s);
  EXPECT_EQ(origin.task_index, 3);
  EXPECT_EQ(origin.first_step, 150);
  EXPECT_EQ(origin.options.rare_share, 0.2);
  EXPECT_EQ(origin.options.population.tau_hi, DriverPopulation{}.tau_hi);
  Scenario other = s;
  other.tags["seed"] = "6";
  EXPECT_NE(message(other).find("another run"), std::string::npos) << message(other);
  other = s;
  other.tags["layout"] = "roundabout";  // task 3 of ["four_way_priority", "t_rbl"] is t_rbl
  EXPECT_NE(message(other).find("t_rbl task"), std::string::npos) << message(other);
  other = s;
  other.tags.clear();
  EXPECT_NE(message(other).find("not a generated scene: no tag seed, task, layout"), std::string::npos) << message(other);
  EXPECT_NE(message(other).find(s.id), std::string::npos);
}


// Realism (realism.h) on the scenes of one simulation: the same scenes as without it, the
// focal fully observed and within the noise of its clean track, late starts and gaps only in
// the history of non-focal tracks, parked cars static, outside the lanes and clear of every
// track; the same bytes twice.
TEST(Generate, RealismAddsNoiseLateStartsAndParkedCarsBesideTheLanes) {
  const TempDir dir("realism");
  GenerateOptions clean = SmallOptions(dir);
  clean.layouts = {LayoutKind::kMultiLane};
  GenerateOptions real = clean;
  real.realism = RealismOptions::Av2();
  const std::vector<Scenario> a = RunTask(clean, 0, nullptr), b = RunTask(real, 0, nullptr), c = RunTask(real, 0, nullptr);
  ASSERT_FALSE(a.empty());
  ASSERT_EQ(a.size(), b.size());
  int late = 0, parked = 0, noisy_steps = 0;
  double max_noise = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    SCOPED_TRACE(b[i].id);
    EXPECT_EQ(a[i].id, b[i].id);
    const Scenario& s = b[i];
    const LaneGraph graph(s.map);
    for (const Track& t : s.tracks) {
      const Track* original = a[i].FindTrack(t.id);
      if (!original) {  // a parked car
        ++parked;
        EXPECT_EQ(t.type, ObjectType::kVehicle);
        // Seen from the current step on (it may start late like any other track), standing
        // still up to the tracker noise, clear of every track (placed 0.3 m clear of the
        // clean tracks; the noise may take some of that).
        for (int k = s.num_observed - 1; k < s.num_timesteps; ++k) EXPECT_TRUE(t.states[k].valid) << k;
        const AgentState& last = t.states.back();
        for (const AgentState& st : t.states)
          if (st.valid) EXPECT_LT(std::hypot(st.x - last.x, st.y - last.y), 1.6);
        for (const Track& o : s.tracks)
          if (&o != &t)
            for (int k = 0; k < s.num_timesteps; ++k)
              EXPECT_FALSE(t.states[k].valid && o.states[k].valid && Overlap(t.states[k], t, o.states[k], o, 0.0))
                  << o.id << " at " << k;
        const auto lane = graph.NearestLane(t.states[0].position(), 10.0);
        EXPECT_TRUE(!lane || lane->distance > 1.5) << t.id << " " << (lane ? lane->distance : -1);
        continue;
      }
      const int now = s.num_observed - 1;
      EXPECT_EQ(t.states[now].valid, original->states[now].valid) << t.id;
      for (int k = 0; k < s.num_timesteps; ++k) {
        if (k >= now) EXPECT_EQ(t.states[k].valid, original->states[k].valid) << t.id << " at " << k;
        if (t.states[k].valid && !original->states[k].valid) ADD_FAILURE() << t.id << " gained step " << k;
        if (!t.states[k].valid) continue;
        const double d = std::hypot(t.states[k].x - original->states[k].x, t.states[k].y - original->states[k].y);
        max_noise = std::max(max_noise, d);
        noisy_steps += d > 1e-9;
      }
      if (t.id == s.focal_track_id) EXPECT_EQ(t.NumValid(), s.num_timesteps);
      if (original->states[0].valid && !t.states[0].valid) ++late;
    }
    ASSERT_EQ(c[i].tracks.size(), s.tracks.size());
    for (size_t j = 0; j < s.tracks.size(); ++j)
      for (int k = 0; k < s.num_timesteps; ++k) EXPECT_EQ(c[i].tracks[j].states[k].x, s.tracks[j].states[k].x);
  }
  EXPECT_GT(late, 0);
  EXPECT_GT(parked, 0);
  EXPECT_GT(noisy_steps, 0);
  EXPECT_LT(max_noise, 0.8);  // 0.1 m sd: 8 sd
  std::printf("realism over %zu scenes: %d late starts, %d parked cars, max noise %.2f m\n", a.size(), late, parked,
              max_noise);
}

// Lateral offsets (realism.h): every vehicle and bicycle track moved across its heading only
// (nothing along it), pedestrians as simulated, the offsets' spread near lateral_offset_m.
TEST(Generate, LateralOffsetsMoveRoadUsersAcrossTheirHeadingOnly) {
  const TempDir dir("lateral");
  GenerateOptions clean = SmallOptions(dir);
  clean.layouts = {LayoutKind::kFourWayPriority};
  GenerateOptions lateral = clean;
  lateral.realism.lateral_offset_m = 0.3;
  const std::vector<Scenario> a = RunTask(clean, 0, nullptr), b = RunTask(lateral, 0, nullptr);
  ASSERT_FALSE(a.empty());
  ASSERT_EQ(a.size(), b.size());
  double sum2 = 0.0, worst_along = 0.0;
  int moved = 0, n = 0, pedestrians = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].tracks.size(), b[i].tracks.size());
    for (size_t j = 0; j < a[i].tracks.size(); ++j) {
      const Track& t = b[i].tracks[j];
      const Track& o = a[i].tracks[j];
      for (int k = 0; k < b[i].num_timesteps; ++k) {
        if (!t.states[k].valid) continue;
        const double dx = t.states[k].x - o.states[k].x, dy = t.states[k].y - o.states[k].y;
        if (t.type == ObjectType::kPedestrian) {
          ++pedestrians;
          EXPECT_EQ(dx, 0.0);
          EXPECT_EQ(dy, 0.0);
          continue;
        }
        const double h = o.states[k].heading;
        worst_along = std::max(worst_along, std::abs(dx * std::cos(h) + dy * std::sin(h)));
        const double across = -dx * std::sin(h) + dy * std::cos(h);
        sum2 += across * across;
        ++n;
        moved += std::abs(across) > 1e-6;
      }
    }
  }
  ASSERT_GT(n, 0);
  EXPECT_LT(worst_along, 1e-9);
  EXPECT_GT(moved, n / 2);
  const double sd = std::sqrt(sum2 / n);
  EXPECT_GT(sd, 0.1);
  EXPECT_LT(sd, 0.6);
  std::printf("lateral offsets over %zu scenes: %d road-user steps, sd %.2f m (asked 0.3), %d pedestrian steps unmoved\n",
              a.size(), n, sd, pedestrians);
}

}  // namespace
}  // namespace cogdrive::generate
