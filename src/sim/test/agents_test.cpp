// Reactive agents (issue 15): a follower that stops behind a stopped ego where log replay
// drives into it, in the agent model alone and in closed loop; IDM agents without the ego
// stay near their logs on the real scenes; bad input is counted, never a crash.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <memory>

#include "cogdrive/core/box.h"
#include "cogdrive/core/error.h"
#include "cogdrive/io/dataset.h"
#include "cogdrive/map/map.h"
#include "cogdrive/predict/predictor.h"
#include "cogdrive/sim/agents.h"
#include "cogdrive/sim/closed_loop.h"
#include "cogdrive/sim/metrics.h"
#include "sim_scenes.h"
#include "test_data.h"

namespace cogdrive::sim {
namespace {

Track Straight(const std::string& id, int steps, double x0, double y0, double speed) {
  return StraightTrack(id, steps, x0, y0, 0.0, speed, 0.1);
}

OrientedBox BoxOf(const AgentState& s) { return {s.position(), s.heading, 4.5, 2.0}; }

// The agent model alone: the ego stands at x = 50; the follower's log drives through it at
// 10 m/s. Replayed, it overlaps the ego; under IDM+ it stops behind, 0.5 .. 5 m back.
TEST(ReactiveAgents, FollowerStopsBehindAStandingEgoWhereReplayHitsIt) {
  Scenario s = BaseScene(100);
  s.tracks.push_back(Straight("ego", 100, 50.0, 0.0, 0.0));
  s.tracks.push_back(Straight("f", 100, 0.0, 0.0, 10.0));
  s.ego_track_id = "ego";
  const EgoView ego{{{50.0, 0.0}, 0.0, 4.5, 2.0}, 0.0, 0.0};
  for (AgentPolicy policy : {AgentPolicy::kLog, AgentPolicy::kIdm}) {
    Scenario live = s;
    Agents agents(s, "ego", 0, policy);
    bool overlap = false;
    for (int t = 0; t + 1 < 100; ++t) {
      agents.Step(t, &ego, &live);
      overlap = overlap || BoxesOverlap(ego.box, BoxOf(live.tracks[1].states[t + 1]));
    }
    if (policy == AgentPolicy::kLog) {
      EXPECT_TRUE(overlap);
      EXPECT_FALSE(agents.IsReactive("f"));
    } else {
      EXPECT_FALSE(overlap);
      EXPECT_TRUE(agents.IsReactive("f"));
      const AgentState& end = live.tracks[1].states[99];
      const double gap = BoxDistance(ego.box, BoxOf(end));
      EXPECT_GT(gap, 0.5);
      EXPECT_LT(gap, 5.0);
      EXPECT_LT(std::hypot(end.vx, end.vy), 0.1);
      EXPECT_EQ(agents.summary().reactive, 1);
    }
  }
}

// Closed loop: a car stands in the ego's lane 60 m ahead, so the planner stops the ego; a
// follower's log keeps 10 m/s. Replayed, the follower drives into the stopped ego (not the
// ego's fault); reactive, it stops behind it and nothing collides.
TEST(ReactiveAgents, ClosedLoopFollowerStopsBehindTheStoppedEgo) {
  Scenario s = BaseScene(100);
  s.tracks.push_back(Straight("ego", 100, 0.0, 0.0, 10.0));
  s.tracks.push_back(Straight("parked", 100, 60.0, 0.0, 0.0));
  s.tracks.push_back(Straight("follower", 100, -15.0, 0.0, 10.0));
  s.ego_track_id = "ego";
  s.focal_track_id = "parked";
  auto predictor = predict::MakePredictor("constant-velocity");
  SimOptions o;
  o.start_s = 0.0;
  o.duration_s = 9.0;
  o.target_speed_mps = 10.0;
  o.keep_cycle_details = false;
  o.agents = AgentPolicy::kLog;
  const RunMetrics replay = ComputeMetrics(RunClosedLoop(s, *predictor, o));
  ASSERT_TRUE(replay.collided()) << MetricsLine(replay);
  EXPECT_EQ(replay.collisions[0].agent_id, "follower");
  EXPECT_FALSE(replay.collisions[0].at_fault);
  EXPECT_EQ(replay.agents, "log");
  o.agents = AgentPolicy::kIdm;
  const SimRun run = RunClosedLoop(s, *predictor, o);
  const RunMetrics reactive = ComputeMetrics(run);
  EXPECT_FALSE(reactive.collided()) << MetricsLine(reactive);
  EXPECT_EQ(reactive.agents, "idm");
  EXPECT_EQ(reactive.reactive_agents, 1);  // the follower; the parked car replays
  EXPECT_EQ(ReplayReasons(reactive.replayed_ids).at("parked"), 1);
  EXPECT_LT(run.ego.back().v, 2.0);  // the ego stopped (or creeps) behind the parked car
  const AgentState& f = run.scene.FindTrack("follower")->states[run.end_step];
  EXPECT_LT(f.x, run.ego.back().x - 4.5);
}

// With the ego removed, the IDM agents of the real scenes re-drive their logs: mean
// displacement from the log over every reactive vehicle and step from 4 s to the end of the
// scene below 0.6 m (what docs/SIM.md states; measured 0.07-0.53 m, printed).
TEST(ReactiveAgents, WithoutTheEgoIdmAgentsStayNearTheirLogs) {
  int scenes = 0;
  for (const char* id : testing::kAv2Ids) {
    const std::string dir = testing::Av2Dir(id);
    if (!std::filesystem::exists(dir)) GTEST_SKIP() << "no shared data";
    const Scenario s = io::ReadScene(dir);
    const int start = 40;
    Agents agents(s, s.ego_track_id, start, AgentPolicy::kIdm);
    Scenario live = s;
    for (Track& t : live.tracks)
      for (int k = start + 1; k < static_cast<int>(t.states.size()); ++k) t.states[k].valid = false;
    double sum = 0, worst = 0;
    int n = 0;
    for (int t = start; t + 1 < s.num_timesteps; ++t) {
      agents.Step(t, nullptr, &live);
      for (size_t i = 0; i < s.tracks.size(); ++i) {
        const AgentState& a = live.tracks[i].states[t + 1];
        const AgentState& b = s.tracks[i].states[t + 1];
        if (!agents.IsReactive(s.tracks[i].id) || !a.valid || !b.valid) continue;
        const double d = Distance(a.position(), b.position());
        sum += d, worst = std::max(worst, d), ++n;
      }
    }
    ASSERT_GT(n, 0) << id;
    const double ade = sum / n;
    std::cout << "[          ] " << id << ": " << agents.summary().reactive << " IDM agents, ADE to log " << ade
              << " m, max " << worst << " m\n";
    EXPECT_LT(ade, 0.6) << id;
    ++scenes;
  }
  EXPECT_EQ(scenes, 4);
}

// Bad input: no map (every vehicle replays, counted), a car far from every lane (drives its
// own logged path), an unknown policy name.
TEST(ReactiveAgents, BadInputIsCountedNeverACrash) {
  Scenario s = BaseScene(60);
  s.tracks.push_back(Straight("ego", 60, 0.0, 0.0, 10.0));
  s.tracks.push_back(Straight("on_lane", 60, 20.0, 0.0, 8.0));
  s.tracks.push_back(Straight("off_lane", 60, 20.0, 40.0, 8.0));
  {
    Agents agents(s, "ego", 0, AgentPolicy::kIdm);
    EXPECT_EQ(agents.summary().reactive, 2);
    EXPECT_EQ(agents.summary().on_logged_path, 1);
    Scenario live = s;
    for (int t = 0; t + 1 < 60; ++t) agents.Step(t, nullptr, &live);
    EXPECT_NEAR(live.tracks[2].states[59].x, s.tracks[2].states[59].x, 0.5);
  }
  s.map = nullptr;
  Agents agents(s, "ego", 0, AgentPolicy::kIdm);
  EXPECT_EQ(agents.summary().reactive, 0);
  EXPECT_EQ(ReplayReasons(agents.summary().replayed_ids).at("no map"), 2);
  Scenario live = s;
  agents.Step(0, nullptr, &live);
  EXPECT_DOUBLE_EQ(live.tracks[1].states[1].x, s.tracks[1].states[1].x);
  EXPECT_THROW(ParseAgentPolicy("carla"), ConfigError);
  EXPECT_EQ(ParseAgentPolicy("sumo"), AgentPolicy::kSumo);
  int fields = 0;
  IdmOptions().ForEachField([&](const char* name, double value) {
    ++fields;
    if (std::string(name) == "max_accel_mps2") {
      EXPECT_EQ(value, 1.5);
    }
  });
  EXPECT_EQ(fields, 18);
  IdmOptions bad;
  bad.min_headway_s = 2.0;  // above the default headway
  EXPECT_THROW(Agents(s, "ego", 0, AgentPolicy::kIdm, bad), ConfigError);
}

}  // namespace
}  // namespace cogdrive::sim
