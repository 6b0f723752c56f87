#include "cogdrive/train/train.h"

#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include <chrono>
#if defined(__GLIBC__)
#include <malloc.h>
#endif
#include <cstdlib>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <ostream>
#include <numeric>
#include <random>
#include <optional>
#include <sstream>
#include <thread>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"
#include "cogdrive/core/hash.h"
#include "cogdrive/io/dataset.h"
#include "cogdrive/model/batch.h"
#include "cogdrive/model/checkpoint.h"
#include "cogdrive/model/config.h"
#include "cogdrive/model/threads.h"
#include "distributed.h"
#include "feature_store.h"
#include "loss_plot.h"

namespace cogdrive::train {

namespace fs = std::filesystem;
using nlohmann::json;
using nlohmann::ordered_json;

namespace {

struct DataConfig {
  std::vector<std::string> train;
  int max_scenes = 0;
  bool strict = false;
  // Each epoch lists a scene with a rare behaviour (Scenario::RareBehaviour(), the
  // generator's tag) this many times, every other scene once: oversampling of the long tail.
  int rare_repeat = 1;
};
struct OptimConfig {
  double lr = 1e-3;              // peak learning rate
  double weight_decay = 0.01;    // AdamW decoupled weight decay
  double beta1 = 0.9, beta2 = 0.999;
  double eps = 1e-8;             // AdamW's denominator floor (larger: near-SGD steps on tiny gradients)
  int warmup_steps = 200;        // linear warm-up from 0
  double min_lr_ratio = 0.05;    // cosine floor, fraction of lr
  double grad_clip_norm = 5.0;   // global L2 norm; 0 = off
};
struct LoopConfig {
  std::string out_dir = "runs/cogdrive";
  int steps = 10000;
  int batch_size = 8;
  int checkpoint_every = 500;
  int log_every = 20;
  int64_t seed = 1;
  int threads = 0;
  std::string device = "cpu";
  // Fine-tuning: the weights of this checkpoint instead of a random initialisation (fresh
  // optimizer, schedule from step 0); its model section and history / future lengths must
  // equal this config's. Empty = random initialisation. Ignored by --resume.
  std::string init_checkpoint;
};
struct TrainConfig {
  model::ModelConfig model;
  DataConfig data;
  OptimConfig optim;
  LoopConfig loop;
};

TrainConfig ParseTrainConfig(const json& j) {
  TrainConfig c;
  model::ConfigSection root(j, "");
  c.model = model::ParseModelConfig(j);
  root.Raw("features");
  root.Raw("model");
  root.Raw("loss");
  root.Raw("comment");
  {
    model::ConfigSection s(root.Child("data"), "data");
    const json& train = s.Raw("train");
    if (train.is_string()) {
      c.data.train.push_back(train.get<std::string>());
    } else if (train.is_array()) {
      for (const auto& p : train) {
        if (!p.is_string()) throw ConfigError("data.train", "expected a path or a list of paths, got " + p.dump());
        c.data.train.push_back(p.get<std::string>());
      }
    } else {
      throw ConfigError("data.train", train.is_null() ? "required: a path or a list of paths"
                                                       : "expected a path or a list of paths, got " + train.dump());
    }
    if (c.data.train.empty()) throw ConfigError("data.train", "expected at least one path");
    s.Get("max_scenes", &c.data.max_scenes);
    s.Get("strict", &c.data.strict);
    s.Get("rare_repeat", &c.data.rare_repeat);
    s.Finish();
    if (c.data.max_scenes < 0) throw ConfigError("data.max_scenes", "expected >= 0");
    if (c.data.rare_repeat < 1) throw ConfigError("data.rare_repeat", "expected >= 1 (1 = no oversampling)");
  }
  {
    model::ConfigSection s(root.Child("optim"), "optim");
    auto& o = c.optim;
    std::string type = "adamw";
    s.Get("type", &type);
    if (type != "adamw") throw ConfigError("optim.type", "unknown optimizer '" + type + "' (known: adamw)");
    s.Get("lr", &o.lr);
    s.Get("weight_decay", &o.weight_decay);
    s.Get("beta1", &o.beta1);
    s.Get("beta2", &o.beta2);
    s.Get("eps", &o.eps);
    s.Get("warmup_steps", &o.warmup_steps);
    s.Get("min_lr_ratio", &o.min_lr_ratio);
    s.Get("grad_clip_norm", &o.grad_clip_norm);
    s.Finish();
    if (!(o.lr > 0)) throw ConfigError("optim.lr", "expected > 0");
    if (!(o.weight_decay >= 0)) throw ConfigError("optim.weight_decay", "expected >= 0");
    if (!(o.beta1 >= 0 && o.beta1 < 1)) throw ConfigError("optim.beta1", "expected in [0, 1)");
    if (!(o.beta2 >= 0 && o.beta2 < 1)) throw ConfigError("optim.beta2", "expected in [0, 1)");
    if (!(o.eps > 0)) throw ConfigError("optim.eps", "expected > 0");
    if (o.warmup_steps < 0) throw ConfigError("optim.warmup_steps", "expected >= 0");
    if (!(o.min_lr_ratio >= 0 && o.min_lr_ratio <= 1)) throw ConfigError("optim.min_lr_ratio", "expected in [0, 1]");
    if (!(o.grad_clip_norm >= 0)) throw ConfigError("optim.grad_clip_norm", "expected >= 0");
  }
  {
    model::ConfigSection s(root.Child("train"), "train");
    auto& l = c.loop;
    s.Get("out_dir", &l.out_dir);
    s.Get("steps", &l.steps);
    s.Get("batch_size", &l.batch_size);
    s.Get("checkpoint_every", &l.checkpoint_every);
    s.Get("log_every", &l.log_every);
    s.Get("seed", &l.seed);
    s.Get("threads", &l.threads);
    s.Get("device", &l.device);
    s.Get("init_checkpoint", &l.init_checkpoint);
    s.Finish();
    if (l.out_dir.empty()) throw ConfigError("train.out_dir", "expected a folder");
    if (l.steps < 1) throw ConfigError("train.steps", "expected >= 1");
    if (l.batch_size < 1) throw ConfigError("train.batch_size", "expected >= 1");
    if (l.checkpoint_every < 1) throw ConfigError("train.checkpoint_every", "expected >= 1");
    if (l.log_every < 1) throw ConfigError("train.log_every", "expected >= 1");
    if (l.threads < 0) throw ConfigError("train.threads", "expected >= 0");
  }
  root.Finish();
  return c;
}

ordered_json ToJson(const TrainConfig& c) {
  ordered_json j = model::ToJson(c.model);
  j["data"]["train"] = c.data.train;
  j["data"]["max_scenes"] = c.data.max_scenes;
  j["data"]["strict"] = c.data.strict;
  j["data"]["rare_repeat"] = c.data.rare_repeat;
  const auto& o = c.optim;
  j["optim"] = {{"type", "adamw"}, {"lr", o.lr}, {"weight_decay", o.weight_decay}, {"beta1", o.beta1},
                {"beta2", o.beta2}, {"eps", o.eps}, {"warmup_steps", o.warmup_steps}, {"min_lr_ratio", o.min_lr_ratio},
                {"grad_clip_norm", o.grad_clip_norm}};
  const auto& l = c.loop;
  j["train"] = {{"out_dir", l.out_dir}, {"steps", l.steps}, {"batch_size", l.batch_size},
                {"checkpoint_every", l.checkpoint_every}, {"log_every", l.log_every},
                {"seed", l.seed}, {"threads", l.threads}, {"device", l.device},
                {"init_checkpoint", l.init_checkpoint}};
  return j;
}

double LearningRate(const OptimConfig& o, int step, int total) {
  if (o.warmup_steps > 0 && step < o.warmup_steps) return o.lr * (step + 1) / o.warmup_steps;
  const double span = std::max(1, total - o.warmup_steps);
  const double progress = std::min(1.0, (step - o.warmup_steps) / span);
  const double floor = o.lr * o.min_lr_ratio;
  return floor + (o.lr - floor) * 0.5 * (1.0 + std::cos(3.14159265358979323846 * progress));
}

std::string Duration(double seconds) {
  const long long s = static_cast<long long>(seconds + 0.5);
  std::ostringstream out;
  if (s >= 3600) out << s / 3600 << "h" << std::setw(2) << std::setfill('0') << (s % 3600) / 60 << "m";
  else if (s >= 60) out << s / 60 << "m" << std::setw(2) << std::setfill('0') << s % 60 << "s";
  else out << s << "s";
  return out.str();
}

// The shuffling position: the engine state at the start of the current epoch and how many
// batches of that epoch are done, so that a resumed run draws the same batches.
struct ShuffleState {
  std::mt19937_64 epoch_start;
  long long epoch = 0, position = 0;
  std::string Serialize() const {
    std::ostringstream engine;
    engine << epoch_start;
    return json{{"engine", engine.str()}, {"epoch", epoch}, {"position", position}}.dump();
  }
  // Next epoch: advance the engine deterministically from the previous epoch's start.
  void NextEpoch() {
    std::mt19937_64 engine = epoch_start;
    engine.discard(1);
    epoch_start.seed(engine());
    ++epoch;
    position = 0;
  }
  void Deserialize(const std::string& text) {
    const json j = json::parse(text);
    std::istringstream engine(j.at("engine").get<std::string>());
    engine >> epoch_start;
    epoch = j.at("epoch").get<long long>();
    position = j.at("position").get<long long>();
  }
};

const std::vector<std::string> kSeries = {"loss", "reg", "cls", "mode", "min_fde", "focal_min_fde"};

// A loaded checkpoint's model config as resolved by LoadModel (keys it predates filled in
// with the values it was trained with), in the run config's JSON form.
json ResolvedModelJson(const model::LoadedModel& loaded) { return json::parse(model::ToJson(loaded.config).dump()); }

// The parameters' (or their gradients') values as one flat CPU float tensor, and back: one
// collective per step (a single bucket; the model is small) on any device.
torch::Tensor Flatten(const std::vector<torch::Tensor>& tensors) {
  std::vector<torch::Tensor> flat;
  for (const auto& t : tensors) flat.push_back(t.detach().to(torch::kCPU, torch::kFloat).reshape({-1}));
  return torch::cat(flat);
}
void Unflatten(const torch::Tensor& flat, std::vector<torch::Tensor>& tensors) {
  torch::NoGradGuard no_grad;
  int64_t at = 0;
  for (auto& t : tensors) {
    const int64_t n = t.numel();
    t.copy_(flat.narrow(0, at, n).view(t.sizes()));
    at += n;
  }
}

}  // namespace

std::string TrainSummary::BriefReport() const {
  std::ostringstream out;
  out << "trained steps " << first_step << ".." << last_step << " on " << num_scenes << " scenes in "
      << Duration(seconds) << " (" << std::fixed << std::setprecision(1) << scenes_per_second
      << " scenes/s); loss " << std::setprecision(4) << first_loss << " -> " << last_loss
      << "; checkpoint " << checkpoint_path;
  if (num_skipped) out << "; " << num_skipped << " inputs skipped";
  return out.str();
}

namespace {

// Runs f on a new thread and waits for it; an exception it throws is rethrown here.
template <class F>
void RunOnOwnThread(F&& f) {
  std::exception_ptr error;
  std::thread thread([&] {
    try {
      f();
    } catch (...) {
      error = std::current_exception();
    }
  });
  thread.join();
  if (error) std::rethrow_exception(error);
}

}  // namespace

namespace {

// The run's files, all in the config's out_dir.
struct RunPaths {
  std::string checkpoint, log, png, store;
  RunPaths(const std::string& dir, int rank)
      : checkpoint((fs::path(dir) / "checkpoint.pt").string()),
        log((fs::path(dir) / "log.jsonl").string()),
        png((fs::path(dir) / "loss_curves.png").string()),
        store((fs::path(dir) / (rank == 0 ? std::string("features.bin") : "features.rank" + std::to_string(rank) + ".bin"))
                  .string()) {}
};

// The config file with the command line's overrides (device, threads).
TrainConfig LoadTrainConfig(const TrainCommandOptions& options) {
  json raw;
  try {
    raw = json::parse(ReadFileText(options.config_path), nullptr, true, /*ignore_comments=*/true);
  } catch (const json::parse_error& e) {
    throw InputError(options.config_path, "", std::string("not valid JSON: ") + e.what());
  }
  TrainConfig cfg = ParseTrainConfig(raw);
  if (!options.device.empty()) cfg.loop.device = options.device;
  if (options.threads >= 0) cfg.loop.threads = options.threads;
  return cfg;
}

// The ranks' process group (null for one process), after checking that the batch divides
// among the ranks and that every rank runs the same config.
std::unique_ptr<ProcessGroup> JoinRanks(const TrainCommandOptions& options, const TrainConfig& cfg, std::ostream& log) {
  const DistributedOptions& dist = options.distributed;
  {
    std::string why;
    if (!dist.IsValid(&why)) throw ConfigError("distributed", why);
  }
  const int world = dist.world_size;
  if (cfg.loop.batch_size % world != 0)
    throw ConfigError("train.batch_size", std::to_string(cfg.loop.batch_size) + " does not divide by the world size " +
                                              std::to_string(world) + " (each rank takes batch_size / world_size scenes)");
  std::unique_ptr<ProcessGroup> group;
  if (world > 1) {
    group = std::make_unique<ProcessGroup>(dist);
    group->CheckSame(ToJson(cfg).dump() + (options.resume ? " resume" : ""), "config");
    if (dist.rank == 0) log << "distributed: " << world << " ranks joined at " << dist.master_addr << ":" << dist.master_port << "\n";
  }
  return group;
}

// The feature file's key: the features config and every source's path, size and
// modification time.
uint64_t FeatureKey(const ordered_json& resolved, const TrainConfig& cfg) {
  uint64_t key = kFnv1aOffset;
  auto mix = [&key](const std::string& text) { key = Fnv1a(text, key); };
  mix(resolved.at("features").dump());
  mix(std::to_string(cfg.data.max_scenes) + (cfg.data.strict ? "strict" : ""));
  for (const auto& path : cfg.data.train) {
    mix(path);
    for (const auto& src : io::ListSceneSources(path)) {
      std::error_code ec;
      mix(src.path + ":" + std::to_string(fs::file_size(src.path, ec)) + ":" +
          std::to_string(fs::last_write_time(src.path, ec).time_since_epoch().count()));
    }
  }
  return key;
}

// Every training scene's features through `add` (data.max_scenes at most); scenes and
// sources that cannot be used are counted in summary->num_skipped and (by the lead) logged.
// Returns how many inputs were skipped.
int ExtractFeatures(const TrainConfig& cfg, bool lead, std::ostream& log, TrainSummary* summary,
                    const std::function<void(const features::SceneFeatures&, bool)>& add) {
  io::LoadOptions load;
  load.strict = cfg.data.strict;
  int count = 0;
  const int skipped_before = summary->num_skipped;
  for (const auto& path : cfg.data.train) {
    if (cfg.data.max_scenes && count >= cfg.data.max_scenes) break;
    const io::LoadSummary ls = io::ForEachScene(path, load, [&](const Scenario& s) {
      try {
        if (std::abs(s.dt_s - 0.1) > 1e-3) throw Error("dt " + std::to_string(s.dt_s) + " s (the model runs at 0.1 s)");
        features::SceneFeatures f = features::ExtractSceneFeatures(s, s.num_observed - 1, cfg.model.features);
        if (std::none_of(f.future_valid.begin(), f.future_valid.end(), [](uint8_t v) { return v != 0; }))
          throw Error("no future states to learn from");
        add(f, !s.RareBehaviour().empty());
        ++count;
      } catch (const Error& e) {
        ++summary->num_skipped;
        if (lead) log << "skipped scene " << s.id << " (" << s.source_path << "): " << e.what() << "\n";
      }
      return !(cfg.data.max_scenes && count >= cfg.data.max_scenes);
    });
    summary->num_skipped += ls.num_skipped;
    if (lead)
      for (const auto& p : ls.problems) log << "skipped " << p.path << ": " << p.message << "\n";
  }
  return summary->num_skipped - skipped_before;
}

// The feature file (made, or reused when its key matches) in *slot; a reused file's skipped
// inputs are added to the summary.
const FeatureStore& OpenFeatureStore(const TrainConfig& cfg, const std::string& path, uint64_t key, bool lead,
                                     std::ostream& log, TrainSummary* summary, std::optional<FeatureStore>* slot) {
  auto extract = [&](const std::function<void(const features::SceneFeatures&, bool)>& add) {
    return ExtractFeatures(cfg, lead, log, summary, add);
  };
  RunOnOwnThread([&] { slot->emplace(path, key, extract); });
  const FeatureStore& store = **slot;
  if (store.size() == 0) throw ConfigError("data.train", "no usable training scene found");
  if (store.reused()) {
    summary->num_skipped += store.skipped();
    if (lead)
      log << "reusing the features in " << path
          << (store.skipped() ? " (" + std::to_string(store.skipped()) + " inputs were skipped when they were extracted)" : "")
          << "\n";
  }
  return store;
}

// --resume: the network, step, RNG states and log (kept up to the checkpoint's step, its
// points into *curve) of the run folder's checkpoint; returns the step.
long long ResumeFromCheckpoint(const RunPaths& paths, const json& mine, bool lead, std::ostream& log,
                               model::CogDriveNet* net, ShuffleState* shuffle, std::vector<CurvePoint>* curve) {
  model::LoadedModel loaded = model::LoadModel(paths.checkpoint, torch::kCPU);
  const json saved = ResolvedModelJson(loaded);
  if (saved.at("model") != mine.at("model") || saved.at("features") != mine.at("features"))
    throw ConfigError("model", "differs from the checkpoint's config (" + paths.checkpoint + "); cannot resume");
  *net = loaded.net;
  const long long step = loaded.state.step;
  if (!loaded.state.host_rng_state.empty()) shuffle->Deserialize(loaded.state.host_rng_state);
  if (loaded.state.torch_rng_state.defined())
  {
    at::Generator generator = torch::globalContext().defaultGenerator(torch::kCPU);  // a shared handle
    generator.set_state(loaded.state.torch_rng_state);
  }
  // Keep the log up to the checkpoint's step.
  std::ifstream in(paths.log);
  std::string line, kept;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    const json j = json::parse(line, nullptr, false);
    if (j.is_discarded() || j.value("step", 0LL) > step) continue;
    kept += line + "\n";
    CurvePoint p;
    p.step = j.value("step", 0LL);
    for (const auto& name : kSeries)
      if (j.contains(name)) p.values[name] = j[name].get<double>();
    curve->push_back(p);
  }
  if (lead) WriteFileAtomic(paths.log, kept);
  if (lead) log << "resumed " << paths.checkpoint << " at step " << step << "\n";
  return step;
}

// Fine-tuning (train.init_checkpoint): its weights, when its network and history / future
// lengths are this config's.
void InitFromCheckpoint(const std::string& init, const json& mine, std::ostream& log, model::CogDriveNet* net) {
  model::LoadedModel loaded = model::LoadModel(init, torch::kCPU);
  const json saved = ResolvedModelJson(loaded);
  for (const char* key : {"history_steps", "future_steps"})
    if (saved.at("features").at(key) != mine.at("features").at(key))
      throw ConfigError("train.init_checkpoint", init + " has features." + key + " " + saved.at("features").at(key).dump() +
                                                     ", this config " + mine.at("features").at(key).dump());
  // The network must be the same; what its scales mean (output_distribution) and whether
  // the score head also scores every agent (agent_scores: the same weights) may change.
  json saved_model = saved.at("model"), my_model = mine.at("model");
  for (const char* key : {"output_distribution", "agent_scores"}) saved_model.erase(key), my_model.erase(key);
  if (saved_model != my_model)
    throw ConfigError("train.init_checkpoint", init + ": its model section differs from this config's (" +
                                                   saved.at("model").dump() + ")");
  // The weights into this config's network (its options, the checkpoint's values).
  torch::NoGradGuard no_grad;
  auto from = loaded.net->named_parameters(), from_buffers = loaded.net->named_buffers();
  // A head this network has and the checkpoint lacks (the correlation head, when the
  // output becomes "gaussian_correlated") keeps its initialisation.
  std::vector<std::string> fresh;
  for (auto& p : (*net)->named_parameters()) {
    if (const torch::Tensor* v = from.find(p.key())) p.value().copy_(*v);
    else if (p.key().rfind("decoder.corr_head.", 0) == 0) fresh.push_back(p.key());
    else throw ConfigError("train.init_checkpoint", init + " has no parameter " + p.key());
  }
  for (auto& b : (*net)->named_buffers()) b.value().copy_(from_buffers[b.key()]);
  log << "initialised from " << init << " (trained " << loaded.state.step << " steps)";
  if (!fresh.empty()) log << "; " << fresh.size() << " new parameters (decoder.corr_head) start from their initialisation";
  log << "\n";
}

// An epoch: every scene once, rare-tagged ones data.rare_repeat times (in store order, to be
// shuffled).
std::vector<int> EpochScenes(const FeatureStore& store, const TrainConfig& cfg, bool lead, std::ostream& log) {
  std::vector<int> epoch;
  int num_rare = 0;
  for (int i = 0; i < static_cast<int>(store.size()); ++i) {
    num_rare += store.rare(i);
    for (int r = 0; r < (store.rare(i) ? cfg.data.rare_repeat : 1); ++r) epoch.push_back(i);
  }
  if (cfg.data.rare_repeat > 1 && lead)
    log << "epoch of " << epoch.size() << " scenes: " << num_rare << " rare-tagged scenes " << cfg.data.rare_repeat
        << " times each\n";
  return epoch;
}

// The log window: sums of the logged values since the last log line.
struct LogWindow {
  std::chrono::steady_clock::time_point start;
  std::map<std::string, double> sums;
  int steps = 0;
  long long scenes = 0;
  bool first = true;
};

// One optimizer step on this rank's share of the global batch (`batch_features`, learning
// rate `lr`): the loss with the global batch's denominators, gradients summed over the ranks,
// clipped. Returns the logged values [10] (double, CPU: loss, reg, cls, mode, mse, nll, yaw,
// min_ade, min_fde, focal_min_fde), the loss shares summed over the ranks and the winner's
// metrics averaged; the all-reduce time goes into window->sums["allreduce_ms"].
torch::Tensor TrainStep(const TrainConfig& cfg, torch::Device device, double lr, long long step, int world,
                        ProcessGroup* group, const std::vector<features::SceneFeatures>& batch_features,
                        model::CogDriveNet& net, std::vector<torch::Tensor>& params, torch::optim::AdamW& optimizer,
                        LogWindow* window) {
  std::vector<const features::SceneFeatures*> batch_scenes;
  for (const auto& f : batch_features) batch_scenes.push_back(&f);
  for (auto& param_group : optimizer.param_groups())
    static_cast<torch::optim::AdamWOptions&>(param_group.options()).lr(lr);

  const model::Batch batch = model::Collate(batch_scenes).To(device);
  model::LossNormalizers norm = model::CountNormalizers(batch);
  if (group) {  // the global batch's denominators
    torch::Tensor n = torch::tensor({norm.steps, norm.focal_steps, norm.scenes, norm.neighbours, norm.others}, torch::kDouble);
    group->AllReduceSum(n, "summing the loss denominators at step " + std::to_string(step + 1));
    norm = {n[0].item<double>(), n[1].item<double>(), n[2].item<double>(), n[3].item<double>(), n[4].item<double>()};
  }
  const model::NetOutput out = net->forward(batch);
  const model::LossTerms loss = model::ComputeLoss(out, batch, cfg.model.loss, &norm);
  optimizer.zero_grad();
  loss.total.backward();
  if (group) {  // the shares' gradients summed: the global batch's gradient
    std::vector<torch::Tensor> grads;
    for (auto& p : params) {
      if (!p.grad().defined()) p.mutable_grad() = torch::zeros_like(p);
      grads.push_back(p.mutable_grad());
    }
    const auto t_reduce = std::chrono::steady_clock::now();
    torch::Tensor flat = Flatten(grads);
    group->AllReduceSum(flat, "averaging the gradients at step " + std::to_string(step + 1));
    Unflatten(flat, grads);
    window->sums["allreduce_ms"] += 1e3 * std::chrono::duration<double>(std::chrono::steady_clock::now() - t_reduce).count();
  }
  if (cfg.optim.grad_clip_norm > 0) torch::nn::utils::clip_grad_norm_(net->parameters(), cfg.optim.grad_clip_norm);
  optimizer.step();
  // The logged values: the loss shares summed over the ranks (the global batch's loss), the
  // winner's metrics averaged over them.
  torch::Tensor logged = torch::stack({loss.total, loss.reg, loss.cls, loss.mode, loss.mse, loss.nll, loss.yaw,
                                       loss.min_ade, loss.min_fde, loss.focal_min_fde})
                             .detach()
                             .to(torch::kCPU, torch::kDouble);
  if (group) {
    group->AllReduceSum(logged, "summing the losses at step " + std::to_string(step + 1));
    logged.narrow(0, 7, 3).div_(world);
  }
  return logged;
}

// Closes the log window at `step`: one line into log.jsonl (the lead's `jsonl`), one point
// of the curve, the summary's first / last loss, and the progress line.
void WriteLogWindow(long long step, double lr, int B, const TrainConfig& cfg, bool lead, bool progress,
                    std::chrono::steady_clock::time_point t_start, LogWindow* window, std::ofstream& jsonl,
                    std::vector<CurvePoint>* curve, TrainSummary* summary, std::ostream& log) {
  const auto now = std::chrono::steady_clock::now();
  const double dt = std::chrono::duration<double>(now - window->start).count();
  const double rate = window->scenes / std::max(dt, 1e-9);
  const double elapsed = std::chrono::duration<double>(now - t_start).count();
  const double eta = (cfg.loop.steps - step) * B / std::max(rate, 1e-9);
  ordered_json line;
  line["step"] = step;
  line["lr"] = lr;
  CurvePoint p;
  p.step = step;
  for (auto& [name, sum] : window->sums) {
    line[name] = sum / window->steps;
    p.values[name] = sum / window->steps;
  }
  line["scenes_per_s"] = rate;
  line["elapsed_s"] = elapsed;
  if (lead) jsonl << line.dump() << "\n" << std::flush;
  curve->push_back(p);
  if (window->first) summary->first_loss = p.values["loss"], window->first = false;
  summary->last_loss = p.values["loss"];
  if (progress && lead) {
    log << "step " << step << "/" << cfg.loop.steps << "  " << std::fixed << std::setprecision(1) << rate
        << " scenes/s  ETA " << Duration(eta) << "  loss " << std::setprecision(4) << p.values["loss"]
        << " (reg " << p.values["reg"] << ", cls " << p.values["cls"] << ", mode " << p.values["mode"]
        << ")  minADE " << std::setprecision(2) << p.values["min_ade"] << " m  minFDE " << p.values["min_fde"]
        << " m  focal minFDE_K " << p.values["focal_min_fde"]
        << " m  lr " << std::scientific << std::setprecision(2) << lr << std::defaultfloat << "\n" << std::flush;
  }
  window->sums.clear();
  window->steps = 0;
  window->scenes = 0;
  window->start = now;
}

}  // namespace

TrainSummary RunTraining(const TrainCommandOptions& options, std::ostream& log) {
  const TrainConfig cfg = LoadTrainConfig(options);
  const torch::Device device = model::ResolveDevice(cfg.loop.device);
  model::SetComputeThreads(cfg.loop.threads);
  const std::unique_ptr<ProcessGroup> group = JoinRanks(options, cfg, log);
  const int world = options.distributed.world_size, rank = options.distributed.rank;
  const bool lead = rank == 0;  // writes the run folder

  TrainSummary summary;
  summary.run_dir = cfg.loop.out_dir;
  fs::create_directories(cfg.loop.out_dir);
  const RunPaths paths(cfg.loop.out_dir, rank);
  summary.checkpoint_path = paths.checkpoint;
  const ordered_json resolved = ToJson(cfg);
  const std::string resolved_text = resolved.dump(2) + "\n";
  if (lead) WriteFileAtomic((fs::path(cfg.loop.out_dir) / "config.resolved.json").string(), resolved_text);

  // --- Data: features of every scene, extracted once into the run folder's feature file and
  // read back a batch at a time (feature_store.h), so memory does not grow with the data.
  // Extracted on a thread of its own: glibc gives that thread its own heap arena, so the
  // extraction's many short-lived allocations (whole shards of scenes) do not fragment the
  // main arena training allocates from (measured, docs/BENCHMARKS.md *Training memory*).
  std::optional<FeatureStore> store_slot;
  const FeatureStore& store = OpenFeatureStore(cfg, paths.store, FeatureKey(resolved, cfg), lead, log, &summary, &store_slot);
  summary.num_scenes = static_cast<int>(store.size());
  Prefetcher prefetch(store);
  // The extraction's short-lived allocations leave free memory in the heap: give it back before
  // training (measured: RSS 290 -> 161 MB at 20 000 scenes), then ~3x faster steps than glibc's
  // default malloc (threads.h). The run's peak is then a training step's (docs/BENCHMARKS.md).
#if defined(__GLIBC__)
  malloc_trim(0);
#endif
  model::ConfigureCpuRuntime();

  // --- Model, optimizer, RNG; resume from the checkpoint when asked.
  torch::manual_seed(cfg.loop.seed);
  ShuffleState shuffle;
  shuffle.epoch_start.seed(static_cast<uint64_t>(cfg.loop.seed));
  model::CogDriveNet net(cfg.model.net);
  const json mine = json::parse(resolved.dump());  // this run's config, compared with checkpoints'
  long long step = 0;
  std::vector<CurvePoint> curve;
  if (options.resume) {
    step = ResumeFromCheckpoint(paths, mine, lead, log, &net, &shuffle, &curve);
  } else {
    if (lead && fs::exists(paths.log)) fs::remove(paths.log);
    if (!cfg.loop.init_checkpoint.empty()) InitFromCheckpoint(cfg.loop.init_checkpoint, mine, log, &net);
  }
  net->to(device);
  net->train();
  std::vector<torch::Tensor> params = net->parameters();
  if (group) {  // every rank starts from rank 0's weights
    torch::Tensor flat = Flatten(params);
    group->Broadcast(flat, "broadcasting the initial weights");
    Unflatten(flat, params);
  }
  torch::optim::AdamW optimizer(net->parameters(), torch::optim::AdamWOptions(cfg.optim.lr)
                                                       .weight_decay(cfg.optim.weight_decay)
                                                       .betas({cfg.optim.beta1, cfg.optim.beta2})
                                                       .eps(cfg.optim.eps));
  if (options.resume) model::LoadOptimizerState(paths.checkpoint, optimizer);
  summary.first_step = summary.last_step = step;

  if (lead) log << "training " << model::CountParameters(*net) << " parameters on " << store.size()
      << " scenes, device " << device.str() << ", " << cfg.loop.threads << " threads (0 = all), run folder "
      << cfg.loop.out_dir << "\n";

  std::ofstream jsonl;
  if (lead) {
    jsonl.open(paths.log, std::ios::app);
    if (!jsonl) throw Error(paths.log + ": cannot open for writing");
  }
  const std::vector<int> epoch = EpochScenes(store, cfg, lead, log);
  const int B = std::min<int>(cfg.loop.batch_size, static_cast<int>(epoch.size()));
  const long long batches_per_epoch = static_cast<long long>(epoch.size()) / B;
  std::vector<int> order;
  auto make_order = [&]() {
    order = epoch;
    std::mt19937_64 engine = shuffle.epoch_start;
    std::shuffle(order.begin(), order.end(), engine);
  };
  make_order();

  auto save = [&]() {
    if (!lead) return;
    model::CheckpointState st;
    st.step = step;
    st.config_json = resolved.dump();
    st.host_rng_state = shuffle.Serialize();
    st.torch_rng_state = torch::globalContext().defaultGenerator(torch::kCPU).get_state();
    model::SaveCheckpoint(paths.checkpoint, net, &optimizer, st);
    if (curve.size() >= 1)
      WriteLossCurves(paths.png, curve, kSeries, "CogDrive training: " + cfg.loop.out_dir);
  };
  // This rank's part of the global batch at `position` of the epoch (its rank stride).
  auto batch_indices = [&](long long position) {
    std::vector<size_t> idx;
    for (int i = rank; i < B; i += world) idx.push_back(static_cast<size_t>(order[position * B + i]));
    return idx;
  };

  const auto t_start = std::chrono::steady_clock::now();
  LogWindow window;
  window.start = t_start;
  long long total_scenes = 0;
  const long long last = options.until_step > 0 ? std::min<long long>(options.until_step, cfg.loop.steps) : cfg.loop.steps;
  while (step < last) {
    if (shuffle.position >= batches_per_epoch) {
      shuffle.NextEpoch();
      make_order();
    }
    // Read from the feature file; the next batch of the epoch is read ahead while this one trains.
    const std::vector<features::SceneFeatures> batch_features = prefetch.Next(batch_indices(shuffle.position));
    ++shuffle.position;
    if (shuffle.position < batches_per_epoch) prefetch.Request(batch_indices(shuffle.position));
    const double lr = LearningRate(cfg.optim, static_cast<int>(step), cfg.loop.steps);
    const torch::Tensor logged =
        TrainStep(cfg, device, lr, step, world, group.get(), batch_features, net, params, optimizer, &window);
    ++step;
    const double total = logged[0].item<double>();
    if (!std::isfinite(total)) throw Error("training diverged at step " + std::to_string(step) + " (loss not finite)");
    const char* names[] = {"loss", "reg", "cls", "mode", "mse", "nll", "yaw", "min_ade", "min_fde", "focal_min_fde"};
    for (int i = 0; i < 10; ++i) window.sums[names[i]] += logged[i].item<double>();
    ++window.steps;
    window.scenes += B;
    total_scenes += B;
    if (step % cfg.loop.log_every == 0 || step == cfg.loop.steps || step == last)  // --until-step: its last step too
      WriteLogWindow(step, lr, B, cfg, lead, options.progress, t_start, &window, jsonl, &curve, &summary, log);
    if (step % cfg.loop.checkpoint_every == 0 || step == cfg.loop.steps || step == last) save();
  }
  if (summary.first_step == step) save();  // nothing to do: still leave a consistent folder
  summary.last_step = step;
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  summary.scenes_per_second = total_scenes / std::max(summary.seconds, 1e-9);
  return summary;
}

}  // namespace cogdrive::train
