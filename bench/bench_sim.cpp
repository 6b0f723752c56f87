// Closed loop on the real Argoverse 2 scenes.
//   BM_ClosedLoop6s: one 6 s run (60 cycles of predict + plan, ego AV from 4.0 s), per
//     predictor, planner variant and agent policy (log replay or reactive IDM); counters give
//     the per-cycle time split.
//   BM_Agents6s: the agents alone over the same 6 s (construction: lane matching and the
//     per-agent fit, then 60 steps against the logged AV as the ego), log vs idm: what the
//     reactive agents add to a run, without the planner's different answers to them.
//   BM_GeneratedAgents: two generated scenes under log replay, IDM and SUMO co-simulation.
//   BM_RealSceneTable: every scene x start time (3.0, 4.0, 5.0 s) x variant (tree + model,
//     tree + lane-following, single-mode + model; without model support: lane-following and
//     constant velocity), the deterministic work budget of `cogdrive sim`; counters give
//     progress against the logged AV, at-fault collisions, fallback share and the whole
//     cycle's p99 (predict + plan + checks). The metrics do not depend on machine load; the
//     times do. Tree + model runs three times (median, mean and spread printed).
//   BM_PlanRealCycle: one cold planning cycle of the slowest kind on a real scene (f4eaa49a
//     at steps 60 and 80, the forecast made once): the planner's time at the work budget.
#include <benchmark/benchmark.h>

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "cogdrive/io/dataset.h"
#include "cogdrive/predict/predictor.h"
#include "cogdrive/sim/closed_loop.h"
#include "cogdrive/sim/plan_step.h"
#include "cogdrive/sim/metrics.h"
#include "cogdrive/sim/sumo_agents.h"
#include "generated_scenes.h"
#ifdef COGDRIVE_HAVE_TORCH
#include "cogdrive/model/model_predictor.h"
#endif

namespace {

using namespace cogdrive;

const Scenario& Scene(const std::string& id) {
  static std::map<std::string, Scenario> cache;
  auto it = cache.find(id);
  if (it == cache.end()) {
    const std::string dir = std::string(COGDRIVE_SHARED_DATA) + "/av2/" + id;
    it = cache.emplace(id, io::ReadScene(dir, {})).first;
  }
  return it->second;
}

// args: scene (0: 624a047f, target 8 m/s; 1: 08a8b0c9, 8 m/s), predictor (0 CV, 1 LF),
// planner (0 tree, 1 single-mode), agents (0 log, 1 idm).
void BM_ClosedLoop6s(benchmark::State& state) {
  const char* ids[] = {"624a047f-598b-4d2f-ba4b-27e6699896dc", "08a8b0c9-f93f-4ade-bcaa-e5348aeca381"};
  const Scenario& scene = Scene(ids[state.range(0)]);
  auto predictor = predict::MakePredictor(state.range(1) == 0 ? "constant-velocity" : "lane-following");
  sim::SimOptions o;
  o.target_speed_mps = 8.0;
  o.variant = state.range(2) == 0 ? sim::PlannerVariant::kTree : sim::PlannerVariant::kSingleMode;
  o.agents = state.range(3) == 0 ? sim::AgentPolicy::kLog : sim::AgentPolicy::kIdm;
  o.keep_cycle_details = false;
  double predict_s = 0, plan_s = 0, cycle_s = 0, qp_s = 0, setup_s = 0, check_s = 0;
  int cycles = 0, fallbacks = 0;
  double qp_iterations = 0, sqp_iterations = 0;
  for (auto _ : state) {
    const sim::SimRun run = sim::RunClosedLoop(scene, *predictor, o);
    for (const auto& c : run.cycles) {
      predict_s += c.predict_s;
      plan_s += c.plan_s;
      cycle_s += c.cycle_s;
      qp_s += c.qp_s;
      setup_s += c.setup_s;
      check_s += c.check_s;
      fallbacks += c.fallback != planner::FallbackKind::kNone;
      qp_iterations += c.qp_iterations;
      sqp_iterations += c.sqp_iterations;
    }
    cycles += run.cycles.size();
  }
  state.SetLabel(std::string(ids[state.range(0)]).substr(0, 8) + " " + predictor->Name() + " " +
                 sim::ToString(o.variant) + " " + sim::ToString(o.agents));
  state.counters["cycles"] = static_cast<double>(cycles) / state.iterations();
  state.counters["predict_ms"] = 1e3 * predict_s / cycles;
  state.counters["plan_ms"] = 1e3 * plan_s / cycles;
  state.counters["qp_ms"] = 1e3 * qp_s / cycles;
  state.counters["setup_ms"] = 1e3 * setup_s / cycles;
  state.counters["check_ms"] = 1e3 * check_s / cycles;
  state.counters["other_ms"] = 1e3 * (cycle_s - predict_s - plan_s) / cycles;
  state.counters["fallback_share"] = static_cast<double>(fallbacks) / cycles;
  state.counters["qp_it"] = qp_iterations / cycles;
  state.counters["sqp_it"] = sqp_iterations / cycles;
}
BENCHMARK(BM_ClosedLoop6s)
    ->Args({0, 0, 0, 0})
    ->Args({0, 1, 0, 0})
    ->Args({0, 1, 0, 1})
    ->Args({0, 1, 1, 0})
    ->Args({1, 1, 0, 0})
    ->Args({1, 1, 0, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(2);

// args: scene (as above), agents (0 log, 1 idm).
void BM_Agents6s(benchmark::State& state) {
  const char* ids[] = {"624a047f-598b-4d2f-ba4b-27e6699896dc", "08a8b0c9-f93f-4ade-bcaa-e5348aeca381"};
  const Scenario& scene = Scene(ids[state.range(0)]);
  const sim::AgentPolicy policy = state.range(1) == 0 ? sim::AgentPolicy::kLog : sim::AgentPolicy::kIdm;
  const Track* av = scene.Ego();
  const int start = 40, end = 100;
  int reactive = 0;
  for (auto _ : state) {
    Scenario live = scene;
    sim::Agents agents(scene, scene.ego_track_id, start, policy);
    for (int t = start; t < end; ++t) {
      const AgentState& e = av->states[t];
      const sim::EgoView ego{{e.position(), e.heading, 4.5, 2.0}, e.vx, e.vy};
      agents.Step(t, &ego, &live);
    }
    reactive = agents.summary().reactive + agents.summary().waiting_pedestrians;
    benchmark::DoNotOptimize(live.tracks.data());
  }
  state.SetLabel(std::string(ids[state.range(0)]).substr(0, 8) + " " + sim::ToString(policy));
  state.counters["reactive_agents"] = reactive;
}
BENCHMARK(BM_Agents6s)->ArgsProduct({{0, 1}, {0, 1}})->Unit(benchmark::kMillisecond)->UseRealTime();

// The four scenes with DATA.md's target speeds.
struct RealScene {
  const char* id;
  double target_mps;
};
constexpr RealScene kRealScenes[] = {{"24520ce8-038f-4e5e-a455-8c06877504ab", 4.0},
                                     {"f4eaa49a-74a1-4829-81b2-052a650878c3", 8.0},
                                     {"08a8b0c9-f93f-4ade-bcaa-e5348aeca381", 8.0},
                                     {"624a047f-598b-4d2f-ba4b-27e6699896dc", 8.0}};

std::unique_ptr<predict::Predictor> VariantPredictor(int variant) {
#ifdef COGDRIVE_HAVE_TORCH
  if (variant != 1)
    return std::make_unique<model::ModelPredictor>(
        model::ModelPredictorOptions{std::string(COGDRIVE_SOURCE_DIR) + "/models/cogdrive.pt", "cpu", 2});
  return predict::MakePredictor("lane-following");
#else
  return predict::MakePredictor(variant == 0 ? "lane-following" : variant == 1 ? "constant-velocity" : "lane-following");
#endif
}

// args: start time x10 (30, 40, 50), variant (0 tree + model, 1 tree + lane-following,
// 2 single-mode + model, 3 tree + model on the coarser branch grid, planner.branch_step 2).
void BM_RealSceneTable(benchmark::State& state) {
  const double start_s = 0.1 * static_cast<double>(state.range(0));
  const int variant = static_cast<int>(state.range(1));
  auto predictor = VariantPredictor(variant);
  double ratio_sum = 0, worst_ratio = 1e9;
  int at_fault = 0, fallbacks = 0, unverified = 0, cycles = 0, runs = 0;
  std::vector<double> cycle_ms;
  for (auto _ : state) {
    for (const RealScene& rs : kRealScenes) {
      sim::SimOptions o;
      o.start_s = start_s;
      o.target_speed_mps = rs.target_mps;
      o.variant = variant == 2 ? sim::PlannerVariant::kSingleMode : sim::PlannerVariant::kTree;
      if (variant == 3) o.planner.branch_step = 2;
      o.keep_cycle_details = false;
      const sim::SimRun run = sim::RunClosedLoop(Scene(rs.id), *predictor, o);
      const sim::RunMetrics m = sim::ComputeMetrics(run);
      ratio_sum += m.progress_ratio;
      worst_ratio = std::min(worst_ratio, m.progress_ratio);
      at_fault += m.at_fault_collision();
      fallbacks += m.fallbacks;
      unverified += m.unverified_fallbacks;
      cycles += m.num_cycles;
      ++runs;
      cycle_ms.insert(cycle_ms.end(), m.cycle_times_ms.begin(), m.cycle_times_ms.end());
    }
  }
  state.SetLabel(std::string("start ") + std::to_string(start_s).substr(0, 3) + " s, " + predictor->Name() + " " +
                 (variant == 2 ? "single-mode" : variant == 3 ? "tree, branch_step 2" : "tree"));
  state.counters["progress_x_log"] = ratio_sum / runs;
  state.counters["worst_x_log"] = worst_ratio;
  state.counters["at_fault_runs"] = static_cast<double>(at_fault) / state.iterations();
  state.counters["fallback_share"] = static_cast<double>(fallbacks) / cycles;
  state.counters["unverified"] = static_cast<double>(unverified) / state.iterations();
  state.counters["cycle_p99_ms"] = sim::ComputePercentiles(cycle_ms).p99;
  state.counters["cycle_p50_ms"] = sim::ComputePercentiles(cycle_ms).p50;
}
// Tree + model, the variant issue 13's real-time bar is about, three times: the host's speed
// moves one run's p99 by about 1 ms, so make bench prints the median (and mean, spread) of
// three, the bar's measure. The other variants once.
BENCHMARK(BM_RealSceneTable)
    ->ArgsProduct({{30, 40, 50}, {0}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(1)
    ->Repetitions(3)
    ->ReportAggregatesOnly(true);
BENCHMARK(BM_RealSceneTable)
    ->ArgsProduct({{30, 40, 50}, {1, 2, 3}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(1);

// One planning cycle on a real scene, cold, as the closed loop's default planner makes it
// (sim::SimOptions::planner: the work budget of 200 QP iterations): f4eaa49a at observed
// step 60 (49 agents beside its parked row, about 2100 QP rows, 16 SQP iterations at the
// budget) or 80. The forecast (the shipped model, parked cars kept standing) is made once;
// each iteration plans from scratch. What the slowest real cycles cost, without the
// forecast: the counters give the QP share, iterations and rows.
void BM_PlanRealCycle(benchmark::State& state) {
  const int step = static_cast<int>(state.range(0));
  auto predictor = VariantPredictor(0);
  const Scenario& scene = Scene(kRealScenes[1].id);
  const sim::SimOptions so;
  planner::PlannerOptions options = so.planner;
  planner::ScenarioProblemOptions scene_options = so.scene;
  scene_options.target_speed_mps = kRealScenes[1].target_mps;
  std::string why;
  planner::Planner first(options);
  const auto made = sim::PlanAtStep(scene, step, predictor.get(), nullptr, scene_options, first, &why);
  if (!made) {
    state.SkipWithError(why.c_str());
    return;
  }
  planner::PlanSummary s;
  std::vector<double> ms, qp_ms;
  for (auto _ : state) {
    planner::Planner planner(options);
    const auto t0 = std::chrono::steady_clock::now();
    s = planner.Plan(made->problem);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    qp_ms.push_back(1e3 * s.qp_time_s);
  }
  std::sort(ms.begin(), ms.end());
  std::sort(qp_ms.begin(), qp_ms.end());
  state.SetLabel(std::string("f4eaa49a step ") + std::to_string(step) + ", " + planner::ToString(s.status));
  state.counters["median_ms"] = ms[ms.size() / 2];
  state.counters["qp_median_ms"] = qp_ms[qp_ms.size() / 2];
  state.counters["qp_it"] = s.qp_iterations;
  state.counters["sqp_it"] = s.sqp_iterations;
  state.counters["rows"] = s.qp_rows;
}
BENCHMARK(BM_PlanRealCycle)->Arg(60)->Arg(80)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

// The SUMO tests' two generated multi_lane scenes (tests/generated_scenes.h), made once.
const std::vector<Scenario>& GeneratedScenes() {
  struct Folder {  // removed at exit
    std::string path =
        (std::filesystem::temp_directory_path() / ("cogdrive_bench_gen_" + std::to_string(::getpid()))).string();
    ~Folder() {
      std::error_code ec;
      std::filesystem::remove_all(path, ec);
    }
  };
  static const Folder dir;
  static const std::vector<Scenario> scenes = cogdrive::testing::GenerateSmallMultiLane(dir.path);
  return scenes;
}

// The reactive agents' slice on generated scenes (issue 15): both scenes, lane-following +
// tree, agents (0 log, 1 idm, 2 sumo: SUMO co-simulation in its own process, netconvert and
// start-up included). Counters: collision runs, at-fault runs, fallback share.
void BM_GeneratedAgents(benchmark::State& state) {
  const sim::AgentPolicy policy = state.range(0) == 0   ? sim::AgentPolicy::kLog
                                  : state.range(0) == 1 ? sim::AgentPolicy::kIdm
                                                        : sim::AgentPolicy::kSumo;
  if (policy == sim::AgentPolicy::kSumo && !sim::SumoAvailable()) {
    state.SkipWithError("built without libsumo");
    return;
  }
  const std::vector<Scenario>& scenes = GeneratedScenes();
  auto predictor = predict::MakePredictor("lane-following");
  int collisions = 0, at_fault = 0, fallbacks = 0, cycles = 0;
  for (auto _ : state) {
    for (const Scenario& scene : scenes) {
      sim::SimOptions o;
      o.agents = policy;
      o.keep_cycle_details = false;
      const sim::RunMetrics m = sim::ComputeMetrics(sim::RunClosedLoop(scene, *predictor, o));
      collisions += !m.collisions.empty();
      at_fault += m.at_fault_collision();
      fallbacks += m.fallbacks;
      cycles += m.num_cycles;
    }
  }
  state.SetLabel(std::to_string(scenes.size()) + " multi_lane scenes, lane-following + tree, " + sim::ToString(policy));
  state.counters["collision_runs"] = static_cast<double>(collisions) / state.iterations();
  state.counters["at_fault_runs"] = static_cast<double>(at_fault) / state.iterations();
  state.counters["fallback_share"] = cycles > 0 ? static_cast<double>(fallbacks) / cycles : 0.0;
}
BENCHMARK(BM_GeneratedAgents)->DenseRange(0, 2)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(2);

}  // namespace
BENCHMARK_MAIN();
