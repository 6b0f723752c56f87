#include "cogdrive/model/checkpoint.h"

#include <filesystem>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"

namespace cogdrive::model {

namespace {
constexpr const char* kFormat = "cogdrive-checkpoint-1";
}

void SaveCheckpoint(const std::string& path, CogDriveNet& net, torch::optim::Optimizer* optimizer,
                    const CheckpointState& state) {
  try {
    torch::serialize::OutputArchive archive;
    archive.write("format", c10::IValue(std::string(kFormat)));
    archive.write("config", c10::IValue(state.config_json));
    archive.write("step", c10::IValue(state.step));
    archive.write("host_rng", c10::IValue(state.host_rng_state));
    if (state.torch_rng_state.defined()) archive.write("torch_rng", state.torch_rng_state, /*is_buffer=*/true);
    torch::serialize::OutputArchive model_archive;
    net->save(model_archive);
    archive.write("model", model_archive);
    if (optimizer) {
      torch::serialize::OutputArchive optim_archive;
      optimizer->save(optim_archive);
      archive.write("optimizer", optim_archive);
    }
    AtomicFile file(path);
    archive.save_to(file.temp_path());
    file.Commit();
  } catch (const c10::Error& e) {
    throw Error(path + ": cannot write checkpoint: " + e.what_without_backtrace());
  }
}

namespace {

torch::serialize::InputArchive OpenArchive(const std::string& path) {
  if (!std::filesystem::is_regular_file(path)) throw Error(path + ": checkpoint not found");
  torch::serialize::InputArchive archive;
  try {
    archive.load_from(path);
  } catch (const c10::Error& e) {
    throw Error(path + ": not a readable checkpoint: " + e.what_without_backtrace());
  }
  c10::IValue format;
  if (!archive.try_read("format", format) || !format.isString() || format.toStringRef() != kFormat)
    throw Error(path + ": not a CogDrive checkpoint (expected format " + kFormat + ")");
  return archive;
}

}  // namespace

LoadedModel LoadModel(const std::string& path, const torch::Device& device) {
  auto archive = OpenArchive(path);
  LoadedModel out;
  try {
    c10::IValue v;
    archive.read("config", v);
    out.state.config_json = v.toStringRef();
    archive.read("step", v);
    out.state.step = v.toInt();
    if (archive.try_read("host_rng", v)) out.state.host_rng_state = v.toStringRef();
    torch::Tensor rng;
    if (archive.try_read("torch_rng", rng, /*is_buffer=*/true)) out.state.torch_rng_state = rng;
  } catch (const c10::Error& e) {
    throw Error(path + ": damaged checkpoint: " + e.what_without_backtrace());
  }
  nlohmann::json config;
  try {
    config = nlohmann::json::parse(out.state.config_json);
  } catch (const nlohmann::json::exception& e) {
    throw Error(path + ": checkpoint config is not JSON: " + e.what());
  }
  // Checkpoints written before a model key existed were trained with that key's first-design
  // value (docs/MODEL.md), not today's default.
  if (config.contains("model") && config["model"].is_object()) {
    auto& m = config["model"];
    if (!m.contains("history_encoder")) m["history_encoder"] = "maxpool";
    if (!m.contains("cv_residual")) m["cv_residual"] = false;
    if (!m.contains("mode_score")) m["mode_score"] = "mean";
    if (!m.contains("modality_queries")) m["modality_queries"] = true;
    if (!m.contains("agent_scores")) m["agent_scores"] = false;
  }
  out.config = ParseModelConfig(config);
  out.net = CogDriveNet(out.config.net);
  try {
    torch::serialize::InputArchive model_archive;
    archive.read("model", model_archive);
    out.net->load(model_archive);
  } catch (const c10::Error& e) {
    throw Error(path + ": checkpoint weights do not match its config: " + e.what_without_backtrace());
  }
  out.net->to(device);
  out.net->eval();
  return out;
}

void LoadOptimizerState(const std::string& path, torch::optim::Optimizer& optimizer) {
  auto archive = OpenArchive(path);
  try {
    torch::serialize::InputArchive optim_archive;
    archive.read("optimizer", optim_archive);
    optimizer.load(optim_archive);
  } catch (const c10::Error& e) {
    throw Error(path + ": no usable optimizer state: " + e.what_without_backtrace());
  }
}

torch::Device ResolveDevice(const std::string& name) {
  if (name == "cpu") return torch::Device(torch::kCPU);
  if (name.rfind("cuda", 0) == 0) {
    if (!torch::cuda::is_available())
      throw ConfigError("--device", "'" + name + "' requested but CUDA is not available "
                        "(this LibTorch build has no CUDA or no GPU is visible); use --device cpu");
    try {
      return torch::Device(name);
    } catch (const c10::Error&) {
      throw ConfigError("--device", "cannot parse '" + name + "' (expected cuda or cuda:N)");
    }
  }
  throw ConfigError("--device", "unknown device '" + name + "' (expected cpu or cuda)");
}

}  // namespace cogdrive::model
