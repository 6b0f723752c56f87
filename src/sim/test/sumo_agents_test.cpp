// SUMO co-simulation (`--agents sumo`, issue 15) on a scene generated here: the rebuilt
// simulation reproduces the log at the start; runs are deterministic, also on two threads at
// once (the runs take turns); SUMO's follower stops behind a standing ego that its log drives
// into; a SUMO process that dies mid-run is an error, not a crash; a real AV2 scene is
// refused by name.
#include "cogdrive/sim/sumo_agents.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "cogdrive/core/box.h"
#include "cogdrive/core/error.h"
#include "cogdrive/generate/generator.h"
#include "cogdrive/io/dataset.h"
#include "cogdrive/predict/predictor.h"
#include "cogdrive/sim/agents.h"
#include "cogdrive/sim/batch.h"
#include "cogdrive/sim/closed_loop.h"
#include "cogdrive/sim/metrics.h"
#include "generated_scenes.h"
#include "test_data.h"

namespace cogdrive::sim {
namespace {

// A temporary folder of this process (ctest runs tests in parallel processes), removed at exit.
struct ProcessDir {
  std::string path;
  explicit ProcessDir(const std::string& name)
      : path(testing::TempDir(name + "_" + std::to_string(::getpid()))) {}
  ~ProcessDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
};

// Two generated multi-lane scenes (lane changes and followers), written as a run folder (shard
// + generate_config.json) and read back as `cogdrive sim` reads them. Made once per process.
const std::vector<Scenario>& GeneratedScenes() {
  static const ProcessDir dir("sumo_agents_gen");
  static const std::vector<Scenario> scenes = cogdrive::testing::GenerateSmallMultiLane(dir.path);
  return scenes;
}

#define SKIP_WITHOUT_LIBSUMO() \
  if (!SumoAvailable()) GTEST_SKIP() << "built without libsumo"

// Every simulated state of a run, to the last bit.
std::string Fingerprint(const SimRun& run) {
  std::ostringstream s;
  s.precision(17);
  for (const EgoSample& e : run.ego)
    s << e.x << ' ' << e.y << ' ' << e.heading << ' ' << e.v << '\n';
  for (const Track& t : run.scene.tracks)
    for (int k = run.start_step; k <= run.end_step; ++k)
      if (t.states[k].valid)
        s << t.id << ' ' << k << ' ' << t.states[k].x << ' ' << t.states[k].y << ' '
          << t.states[k].heading << '\n';
  return s.str();
}

SimOptions SumoSim() {
  SimOptions o;
  o.agents = AgentPolicy::kSumo;
  o.keep_cycle_details = false;
  return o;
}

TEST(SumoAgents, RebuiltSimulationMatchesTheLogAtTheStartAndRunsRepeatIdentically) {
  SKIP_WITHOUT_LIBSUMO();
  ASSERT_FALSE(GeneratedScenes().empty());
  const Scenario& scene = GeneratedScenes().front();
  auto predictor = predict::MakePredictor("lane-following");
  const SimRun first = RunClosedLoop(scene, *predictor, SumoSim());
  EXPECT_EQ(first.agents.policy, "sumo");
  EXPECT_GT(first.agents.reactive, 0);
  EXPECT_LT(first.agents.sumo_start_error_m, 0.3);  // the log is SUMO's FCD, smoothed over +-0.3 s
  const RunMetrics m1 = ComputeMetrics(first);
  EXPECT_EQ(m1.agents, "sumo");

  // Again, and twice more on two threads at once (they take turns on libsumo).
  const SimRun second = RunClosedLoop(scene, *predictor, SumoSim());
  SimRun a, b;
  auto pa = predict::MakePredictor("lane-following"), pb = predict::MakePredictor("lane-following");
  std::thread ta([&] { a = RunClosedLoop(scene, *pa, SumoSim()); });
  std::thread tb([&] { b = RunClosedLoop(scene, *pb, SumoSim()); });
  ta.join();
  tb.join();
  const std::string f = Fingerprint(first);
  EXPECT_EQ(Fingerprint(second), f);
  EXPECT_EQ(Fingerprint(a), f);
  EXPECT_EQ(Fingerprint(b), f);
  const RunMetrics m2 = ComputeMetrics(second);
  EXPECT_EQ(m2.collisions.size(), m1.collisions.size());
  EXPECT_EQ(m2.min_distance_m, m1.min_distance_m);
  EXPECT_EQ(m2.progress_m, m1.progress_m);
  EXPECT_EQ(m2.replayed_steps, m1.replayed_steps);
  EXPECT_EQ(m2.reactive_agents, m1.reactive_agents);
}

// An ego E (any vehicle of the scene) standing at its start pose, and a follower F whose log
// reaches E's box 2..6 s later (time to brake). Replayed, F drives into E; driven by SUMO it
// brakes behind it (in the scene found: from 16.7 m/s to 0.7 m/s, 3.2 m behind, after 6 s).
TEST(SumoAgents, FollowerStopsBehindAStandingEgoWhereItsLogDrivesIntoIt) {
  SKIP_WITHOUT_LIBSUMO();
  const int start = 40;
  for (const Scenario& scene : GeneratedScenes()) {
    for (const Track& ego : scene.tracks) {
      if (ego.type != ObjectType::kVehicle || !ego.ValidAt(start)) continue;
      const OrientedBox box = AgentBox(ego, ego.states[start]);
      const Track* follower = nullptr;
      for (const Track& f : scene.tracks) {
        if (&f == &ego || f.type != ObjectType::kVehicle || !f.ValidAt(start)) continue;
        if (BoxDistance(box, AgentBox(f, f.states[start])) < 5.0) continue;  // too close to stop
        int hit = -1;
        for (int k = start; k < std::min(start + 60, scene.num_timesteps) && hit < 0; ++k)
          if (f.ValidAt(k) && BoxDistance(box, AgentBox(f, f.states[k])) <= 0.0) hit = k;
        if (hit >= start + 20) follower = &f;
        if (follower) break;
      }
      if (!follower) continue;
      SCOPED_TRACE(scene.id + ": ego " + ego.id + ", follower " + follower->id);
      const EgoView standing{box, 0.0, 0.0};
      Scenario live = scene;
      Agents agents(scene, ego.id, start, AgentPolicy::kSumo);
      double min_gap = 1e9, end_speed = 1e9;
      const int fi = static_cast<int>(follower - scene.tracks.data());
      for (int t = start; t + 1 < std::min(start + 60, scene.num_timesteps); ++t) {
        agents.Step(t, &standing, &live, &standing);
        const AgentState& s = live.tracks[fi].states[t + 1];
        ASSERT_TRUE(s.valid) << "step " << t + 1;
        min_gap = std::min(min_gap, BoxDistance(box, AgentBox(*follower, s)));
        end_speed = std::hypot(s.vx, s.vy);
      }
      EXPECT_TRUE(agents.IsReactive(follower->id));
      EXPECT_GT(min_gap, 0.0) << "SUMO's follower drove into the standing ego";
      EXPECT_LT(min_gap, 15.0) << "it stops behind the ego, not somewhere else";
      EXPECT_LT(end_speed, 1.0);  // SUMO's Krauss model creeps up to its min gap (2-3 m here)
      return;                     // one pair shows it
    }
  }
  FAIL() << "no vehicle pair in the generated scenes where a follower's log drives into a standing "
            "vehicle";
}

// One step of a co-simulation of `scene` from step 40, with SUMO driving its agents.
void ExpectAStepDrivenBySumo(SumoAgents& agents, const Scenario& scene) {
  Scenario live = scene;
  agents.Step(40, nullptr, &live);
  AgentsSummary summary;
  agents.Summarise(&summary);
  EXPECT_GT(summary.reactive, 0);
}

// The start check: with a tolerance below the log's smoothing the rebuilt simulation is
// refused, naming the scene and the agent; SUMO is closed again, so the next run works; a
// nested run on the same thread and a bad option are errors, not a deadlock.
TEST(SumoAgents, FailedStartCheckNamesTheAgentAndTheNextRunWorks) {
  SKIP_WITHOUT_LIBSUMO();
  const Scenario& scene = GeneratedScenes().front();
  SumoOptions strict;
  strict.max_start_error_m = 1e-6;
  try {
    SumoAgents agents(scene, scene.focal_track_id, 40, strict);
    FAIL() << "expected the start check to fail";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(scene.id), std::string::npos) << what;
    EXPECT_NE(what.find("does not reproduce the log at the start (agent "), std::string::npos)
        << what;
  }
  {
    SumoAgents agents(scene, scene.focal_track_id, 40, SumoOptions{});
    ExpectAStepDrivenBySumo(agents, scene);
    // A second co-simulation on this thread while the first runs would wait for itself.
    EXPECT_THROW(SumoAgents(scene, scene.focal_track_id, 40, SumoOptions{}), Error);
  }
  SumoOptions bad;
  bad.max_start_error_m = 0.0;
  EXPECT_THROW(SumoAgents(scene, scene.focal_track_id, 40, bad), ConfigError);
}

// Kills this process's `sumo` children (the co-simulation's server), as a crash inside SUMO
// would end them; returns how many.
int KillSumoChildren() {
  int killed = 0;
  for (const auto& entry : std::filesystem::directory_iterator("/proc")) {
    std::ifstream stat(entry.path() / "stat");
    std::string pid, comm, state, ppid;
    if (!(stat >> pid >> comm >> state >> ppid)) continue;
    if (comm == "(sumo)" && ppid == std::to_string(::getpid()) && ::kill(std::stoi(pid), SIGKILL) == 0)
      ++killed;
  }
  return killed;
}

// SUMO runs in its own process: when it dies mid-run (SUMO 1.15 segfaults on
// highway_merge-4242-6-22-v32 of out/gen240, docs/SIM.md), the run ends with an Error naming
// the scene and the step, and the next run works.
TEST(SumoAgents, ADeadSumoProcessIsAnErrorAndTheNextRunWorks) {
  SKIP_WITHOUT_LIBSUMO();
  const Scenario& scene = GeneratedScenes().front();
  {
    SumoAgents agents(scene, scene.focal_track_id, 40, SumoOptions{});
    Scenario live = scene;
    agents.Step(40, nullptr, &live);
    ASSERT_EQ(KillSumoChildren(), 1);
    try {
      for (int t = 41; t < 60; ++t) agents.Step(t, nullptr, &live);
      FAIL() << "expected an error once the sumo process is gone";
    } catch (const Error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(scene.id), std::string::npos) << what;
      EXPECT_NE(what.find("SUMO step 41"), std::string::npos) << what;
    }
  }
  SumoAgents next(scene, scene.focal_track_id, 40, SumoOptions{});
  ExpectAStepDrivenBySumo(next, scene);
}

TEST(SumoAgents, RealSceneIsRefusedNamingTheSceneAndWhatIsMissing) {
  const std::string dir = testing::Av2Dir(testing::kAv2Ids[0]);
  std::vector<Scenario> scenes;
  io::ForEachScene(dir, {}, [&](const Scenario& s) {
    scenes.push_back(s);
    return false;
  });
  ASSERT_EQ(scenes.size(), 1u);
  auto predictor = predict::MakePredictor("lane-following");
  try {
    RunClosedLoop(scenes[0], *predictor, SumoSim());
    FAIL() << "expected an error";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(scenes[0].id), std::string::npos) << what;
    EXPECT_NE(what.find(SumoAvailable() ? "not a generated scene" : "built without libsumo"),
              std::string::npos)
        << what;
  }
  // In a batch: the scene is skipped and named, the batch goes on.
  BatchOptions b;
  b.paths = {dir};
  b.sim = SumoSim();
  const ProcessDir out("sumo_agents_batch");
  b.out_dir = out.path;
  b.pictures = 0;
  std::ostringstream problems;
  b.problems = &problems;
  const BatchSummary summary = RunBatch(b, {{predictor.get(), PlannerVariant::kTree}});
  EXPECT_TRUE(summary.skipped);
  EXPECT_TRUE(summary.runs.empty());
  EXPECT_NE(problems.str().find(scenes[0].id), std::string::npos) << problems.str();
}

}  // namespace
}  // namespace cogdrive::sim
