// Inference and training throughput of the CogDrive model at the shipped size
// (configs/cogdrive_cpu.json: width 64, 4 heads, L_e = L_d = 2, k = 16, K = 6, 6 s at 10 Hz)
// on synthetic scenes of A agents and L lane segments. Untrained weights: the cost does not
// depend on them. Threads: torch's intra-op pool COGDRIVE_THREADS (default 1), OpenBLAS
// COGDRIVE_BLAS_THREADS (default 1; model/threads.h), row blocks of an inference pass
// COGDRIVE_WORKERS (default 2; CogDriveNet::SetCpuWorkers; training runs one block). The
// defaults are what ModelPredictor with threads = 2 (the CLI's default) runs, the fastest
// setting measured on 2 cores; BM_PredictScene goes through ModelPredictor itself, and
// BM_TrainStep runs like the shipped training (one thread).
#include <benchmark/benchmark.h>

#include <torch/torch.h>
#include <torch/csrc/autograd/profiler_legacy.h>

#include <cstdio>
#include <cstdlib>
#include <unistd.h>
#include <memory>

#include "cogdrive/model/batch.h"
#include "cogdrive/model/config.h"
#include "cogdrive/model/checkpoint.h"
#include "cogdrive/model/loss.h"
#include "cogdrive/model/model_predictor.h"
#include "cogdrive/model/network.h"
#include "cogdrive/model/synthetic_scene.h"
#include "cogdrive/model/threads.h"

namespace {

using namespace cogdrive;

int EnvInt(const char* name, int fallback) {
  const char* v = std::getenv(name);
  return v ? std::atoi(v) : fallback;
}

// The shipped config's network and features (configs/cogdrive_cpu.json: the defaults plus 8
// route lane edges per agent) at the given scene size; COGDRIVE_WIDTH=N benchmarks another
// width (the sizes compared in docs/MODEL.md).
model::ModelConfig ShippedConfig(int agents, int lanes) {
  model::ModelConfig c = model::ParseModelConfig(nlohmann::json::object());
  c.features.max_agents = agents;
  c.features.max_lanes = lanes;
  c.features.route_lane_neighbors = EnvInt("COGDRIVE_ROUTE_LANES", 8);
  c.net.hidden(EnvInt("COGDRIVE_WIDTH", 64));
  return c;
}

struct Fixture {
  model::ModelConfig config;
  model::CogDriveNet net{nullptr};
  std::vector<features::SceneFeatures> scenes;
  Fixture(int agents, int lanes, int num_scenes) : config(ShippedConfig(agents, lanes)) {
    model::SetComputeThreads(EnvInt("COGDRIVE_THREADS", 1), EnvInt("COGDRIVE_BLAS_THREADS", 1));
    // As ModelPredictor and training do; COGDRIVE_MALLOC_DEFAULTS=1 keeps glibc's malloc
    // defaults, COGDRIVE_FTZ=0 keeps denormals.
    model::CpuRuntimeOptions runtime;
    runtime.flush_denormals = EnvInt("COGDRIVE_FTZ", 1) != 0;
    model::ConfigureCpuRuntime(runtime);
    torch::manual_seed(1);
    net = model::CogDriveNet(config.net);
    net->SetCpuWorkers(EnvInt("COGDRIVE_WORKERS", 2));
    for (int i = 0; i < num_scenes; ++i)
      scenes.push_back(features::ExtractSceneFeatures(model::SyntheticScene(agents, lanes, i + 1), 49, config.features));
  }
  model::Batch MakeBatch(int first, int n) const {
    std::vector<const features::SceneFeatures*> p;
    for (int i = 0; i < n; ++i) p.push_back(&scenes[(first + i) % scenes.size()]);
    return model::Collate(p);
  }
};

// One scene: collate + forward (features extracted beforehand; see BM_Features).
void BM_InferScene(benchmark::State& state) {
  Fixture f(state.range(0), state.range(1), 1);
  f.net->eval();
  torch::InferenceMode guard;
  for (auto _ : state) {
    auto out = f.net->forward(f.MakeBatch(0, 1));
    benchmark::DoNotOptimize(out.positions.data_ptr<float>());
  }
  state.counters["agents"] = f.scenes[0].num_agents;
  state.counters["lanes"] = f.scenes[0].num_lanes;
  state.counters["params"] = model::CountParameters(*f.net);
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_InferScene)->Args({32, 80})->Args({64, 160})->Args({128, 320})->Unit(benchmark::kMillisecond)->UseRealTime();

// Eight scenes in one forward pass; items/s = scenes/s.
void BM_InferBatch8(benchmark::State& state) {
  Fixture f(state.range(0), state.range(1), 8);
  f.net->eval();
  torch::InferenceMode guard;
  for (auto _ : state) {
    auto out = f.net->forward(f.MakeBatch(0, 8));
    benchmark::DoNotOptimize(out.positions.data_ptr<float>());
  }
  state.SetItemsProcessed(8 * state.iterations());
}
BENCHMARK(BM_InferBatch8)->Args({32, 80})->Args({64, 160})->Args({128, 320})->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_Features(benchmark::State& state) {
  const model::ModelConfig c = ShippedConfig(state.range(0), state.range(1));
  const Scenario s = model::SyntheticScene(state.range(0), state.range(1), 1);
  for (auto _ : state) benchmark::DoNotOptimize(features::ExtractSceneFeatures(s, 49, c.features).num_agents);
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_Features)->Args({32, 80})->Args({64, 160})->Args({128, 320})->Unit(benchmark::kMillisecond);

// End to end through ModelPredictor (threads = COGDRIVE_WORKERS, default 2): features,
// collate, forward and the forecast in the map frame, for one scene of A agents / L lanes.
void BM_PredictScene(benchmark::State& state) {
  const model::ModelConfig c = ShippedConfig(state.range(0), state.range(1));
  torch::manual_seed(1);
  model::CogDriveNet net(c.net);
  model::CheckpointState st;
  st.config_json = model::ToJson(c).dump();
  const std::string path = "/tmp/cogdrive_bench_predict_" + std::to_string(::getpid()) + ".pt";
  model::SaveCheckpoint(path, net, nullptr, st);
  model::ModelPredictor predictor({.checkpoint_path = path, .device = "cpu", .threads = EnvInt("COGDRIVE_WORKERS", 2)});
  std::remove(path.c_str());
  const Scenario s = model::SyntheticScene(state.range(0), state.range(1), 1);
  const predict::PredictionRequest request{&s, s.num_observed - 1, {}, 60, {}};
  for (auto _ : state) benchmark::DoNotOptimize(predictor.Predict(request).agents.size());
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_PredictScene)->Args({32, 80})->Args({64, 160})->Args({128, 320})->Unit(benchmark::kMillisecond)->UseRealTime();

// Training: forward + loss + backward + AdamW step on batches of 4 scenes; items/s = scenes/s.
void BM_TrainStep(benchmark::State& state) {
  Fixture f(state.range(0), state.range(1), 8);
  f.net->train();
  torch::optim::AdamW opt(f.net->parameters(), torch::optim::AdamWOptions(1e-3));
  int i = 0;
  for (auto _ : state) {
    const model::Batch b = f.MakeBatch(i, 4);
    i += 4;
    auto loss = model::ComputeLoss(f.net->forward(b), b, f.config.loss);
    opt.zero_grad();
    loss.total.backward();
    torch::nn::utils::clip_grad_norm_(f.net->parameters(), 5.0);
    opt.step();
  }
  state.SetItemsProcessed(4 * state.iterations());
}
BENCHMARK(BM_TrainStep)->Args({32, 80})->Args({64, 160})->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

// COGDRIVE_PROFILE=trace.json: instead of the benchmarks, one 64-agent / 160-lane forward
// pass (after 5 warm-up passes) under LibTorch's profiler, written as a Chrome trace
// (tools/ or chrome://tracing to read it; one event per operator with its time).
int main(int argc, char** argv) {
  if (const char* trace = std::getenv("COGDRIVE_PROFILE")) {
    Fixture f(64, 160, 1);
    f.net->eval();
    volatile float tiny = 1e-39f;
    const float product = tiny * 1.0f;
    std::fprintf(stderr, "denormals flushed on this thread: %s\n", product == 0.0f ? "yes" : "no");
    torch::InferenceMode guard;
    for (int i = 0; i < 5; ++i) f.net->forward(f.MakeBatch(0, 1));
    {
      torch::autograd::profiler::RecordProfile profile(trace);
      for (int i = 0; i < 10; ++i) f.net->forward(f.MakeBatch(0, 1));
    }
    return 0;
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
