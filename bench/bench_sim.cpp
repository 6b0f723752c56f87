// Closed loop: one 6 s run of a real Argoverse 2 scene (60 cycles of predict + plan, ego AV
// from 4.0 s), per predictor and planner variant; counters give the per-cycle time split.
#include <benchmark/benchmark.h>

#include <map>
#include <string>

#include "cogdrive/io/dataset.h"
#include "cogdrive/predict/predictor.h"
#include "cogdrive/sim/closed_loop.h"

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
// planner (0 tree, 1 single-mode).
void BM_ClosedLoop6s(benchmark::State& state) {
  const char* ids[] = {"624a047f-598b-4d2f-ba4b-27e6699896dc", "08a8b0c9-f93f-4ade-bcaa-e5348aeca381"};
  const Scenario& scene = Scene(ids[state.range(0)]);
  auto predictor = predict::MakePredictor(state.range(1) == 0 ? "constant-velocity" : "lane-following");
  sim::SimOptions o;
  o.target_speed_mps = 8.0;
  o.variant = state.range(2) == 0 ? sim::PlannerVariant::kTree : sim::PlannerVariant::kSingleMode;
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
                 sim::ToString(o.variant));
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
    ->Args({0, 0, 0})
    ->Args({0, 1, 0})
    ->Args({0, 1, 1})
    ->Args({1, 1, 0})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(2);

}  // namespace
BENCHMARK_MAIN();
