// Planner benchmarks: the tree-QP solver against the Ipopt backend on identical problems,
// K = 1, 3, 6 modes and horizons of 30, 50, 60 steps (dt = 0.1 s), single thread.
//
//   BM_PlanClosedLoop/<backend>/K/N  one replanning cycle inside a closed loop (the ego moves
//                                    along its plan, the forecast advances 0.1 s per cycle;
//                                    warm-started from the previous cycle, reset every 20)
//   BM_PlanCold/<backend>/K/N        one cycle with no previous plan
//   BM_QpSolve/<backend>/K/N         one QP (the planner's last SQP iterate), identical for both
// Counters: median_ms (median wall time per cycle / solve), median_cpu_ms (the same in thread
// CPU time: robust when other processes share the core), sqp and qp iterations per cycle,
// fallbacks (cycles that returned the fallback).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <vector>

#include "cogdrive/planner/ipopt_qp.h"
#include "cogdrive/planner/planner.h"
#include "cogdrive/planner/testing/scenes.h"
#include "cogdrive/planner/tree_qp.h"

namespace {

using namespace cogdrive::planner;

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// Thread CPU time in milliseconds.
double CpuMs() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return 1e3 * static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_nsec);
}

PlannerOptions Options(bool ipopt, int steps) {
  PlannerOptions o;
  o.horizon_steps = steps;
  o.backend = ipopt ? QpBackendType::kIpopt : QpBackendType::kTree;
  o.time_budget_s = 10.0;  // measure the solve, never the fallback
  return o;
}

// Per-cycle wall and CPU times and iteration counts of a benchmark's Plan calls.
struct PlanStats {
  std::vector<double> ms, cpu_ms;
  double sqp = 0, qp = 0, fallbacks = 0, runs = 0;

  PlanSummary Plan(Planner& planner, const PlanningProblem& problem) {
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = CpuMs();
    PlanSummary s = planner.Plan(problem);
    cpu_ms.push_back(CpuMs() - c0);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
                     .count());
    sqp += s.sqp_iterations;
    qp += s.qp_iterations;
    fallbacks += s.used_fallback();
    runs += 1;
    return s;
  }
  void Report(benchmark::State& state) const {
    state.counters["median_ms"] = Median(ms);
    state.counters["median_cpu_ms"] = Median(cpu_ms);
    state.counters["sqp_it"] = sqp / runs;
    state.counters["qp_it"] = qp / runs;
    state.counters["fallbacks"] = fallbacks;
  }
};

void BM_PlanClosedLoop(benchmark::State& state) {
  const bool ipopt = state.range(0) == 1;
  const int modes = static_cast<int>(state.range(1));
  const int steps = static_cast<int>(state.range(2));
  Planner planner(Options(ipopt, steps));
  PlanStats stats;
  int cycle = 0;
  PlanningProblem problem = BenchmarkScene(modes, steps);
  for (auto _ : state) {
    const PlanSummary s = stats.Plan(planner, problem);
    state.PauseTiming();
    if (++cycle == 20) {
      cycle = 0;
      planner.Reset();
      problem = BenchmarkScene(modes, steps);
    } else {
      const TrajectoryPoint& p = s.execute[1];
      problem = BenchmarkScene(modes, steps, 0.1 * cycle);
      problem.ego = {p.x, p.y, p.v, p.heading, p.acceleration, p.steering};
    }
    state.ResumeTiming();
  }
  stats.Report(state);
}

void BM_PlanCold(benchmark::State& state) {
  const bool ipopt = state.range(0) == 1;
  const int modes = static_cast<int>(state.range(1));
  const int steps = static_cast<int>(state.range(2));
  Planner planner(Options(ipopt, steps));
  const PlanningProblem problem = BenchmarkScene(modes, steps);
  PlanStats stats;
  for (auto _ : state) {
    planner.Reset();
    const PlanSummary s = stats.Plan(planner, problem);
  }
  stats.Report(state);
}

void BM_QpSolve(benchmark::State& state) {
  const bool ipopt = state.range(0) == 1;
  const int modes = static_cast<int>(state.range(1));
  const int steps = static_cast<int>(state.range(2));
  Planner planner(Options(false, steps));
  planner.Plan(BenchmarkScene(modes, steps));
  const TreeQp qp = planner.last_qp();
  TreeQpOptions tree_options;
  tree_options.tolerance = 1e-8;
  TreeQpSolver tree(tree_options);
  IpoptQpSolver ip;
  TreeQpBackend* backend = ipopt ? static_cast<TreeQpBackend*>(&ip) : &tree;
  TreeQpSolution x;
  std::vector<double> ms;
  double iters = 0, runs = 0;
  for (auto _ : state) {
    const TreeQpSummary s = backend->Solve(qp, &x, nullptr);
    ms.push_back(1e3 * s.solve_time_s);
    iters += s.iterations;
    runs += 1;
  }
  state.counters["median_ms"] = Median(ms);
  state.counters["qp_it"] = iters / runs;
  state.counters["nodes"] = static_cast<double>(qp.nodes.size());
  state.counters["rows"] = qp.NumSoftRows();
}

void Args(benchmark::internal::Benchmark* b, int backend) {
  b->ArgNames({"ipopt", "K", "N"});
  for (int k : {1, 3, 6})
    for (int n : {30, 50, 60}) b->Args({backend, k, n});
  b->Unit(benchmark::kMillisecond);
}
void TreeArgs(benchmark::internal::Benchmark* b) { Args(b, 0); }
void IpoptArgs(benchmark::internal::Benchmark* b) { Args(b, 1); }

// Fixed cycle counts: closed loops cover whole 20-cycle episodes (1 cold + 19 warm cycles
// each), so every backend's median is over the same mix; Ipopt gets fewer (seconds each).
BENCHMARK(BM_PlanClosedLoop)->Apply(TreeArgs)->Iterations(400);
BENCHMARK(BM_PlanClosedLoop)->Apply(IpoptArgs)->Iterations(40);
BENCHMARK(BM_PlanCold)->Apply(TreeArgs);
BENCHMARK(BM_PlanCold)->Apply(IpoptArgs)->Iterations(3);
BENCHMARK(BM_QpSolve)->Apply(TreeArgs);
BENCHMARK(BM_QpSolve)->Apply(IpoptArgs)->Iterations(3);

}  // namespace

BENCHMARK_MAIN();
