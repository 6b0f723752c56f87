#include <algorithm>
#include <map>

#include "cogdrive/core/error.h"
#include "cogdrive/predict/baselines.h"
#include "cogdrive/predict/predictor.h"

namespace cogdrive::predict {

namespace {

CheckpointFactory& Checkpoints() {
  static CheckpointFactory factory;
  return factory;
}

std::map<std::string, PredictorFactory>& Registry() {
  static std::map<std::string, PredictorFactory> registry{
      {"constant-velocity", [] { return std::make_unique<ConstantVelocityPredictor>(); }},
      {"lane-following", [] { return std::make_unique<LaneFollowingPredictor>(); }},
  };
  return registry;
}

}  // namespace

std::unique_ptr<Predictor> MakePredictor(const std::string& name) {
  const auto& registry = Registry();
  auto it = registry.find(name);
  if (it == registry.end()) {
    std::string known;
    for (const auto& [n, f] : registry) known += (known.empty() ? "" : ", ") + n;
    throw ConfigError("predictor", "unknown predictor '" + name + "' (known: " + known + ")");
  }
  return it->second();
}

std::vector<std::string> PredictorNames() {
  std::vector<std::string> names;
  for (const auto& [n, f] : Registry()) names.push_back(n);
  return names;  // std::map: sorted
}

int ClampHorizon(const Predictor& predictor, int wanted) {
  const int max_steps = predictor.MaxHorizonSteps();
  return max_steps > 0 ? std::min(wanted, max_steps) : wanted;
}

std::unique_ptr<Predictor> MakePredictor(const PredictorSpec& spec) {
  if (spec.checkpoint.empty()) return MakePredictor(spec.name);
  if (!Checkpoints()) throw ConfigError("--model", "no model support in this build (" + spec.checkpoint + ")");
  return Checkpoints()(spec);
}

void RegisterCheckpointFactory(CheckpointFactory factory) { Checkpoints() = std::move(factory); }
bool CheckpointsSupported() { return static_cast<bool>(Checkpoints()); }

void RegisterPredictor(const std::string& name, PredictorFactory factory) {
  COGDRIVE_CHECK(factory != nullptr, "RegisterPredictor needs a factory");
  Registry()[name] = std::move(factory);
}

}  // namespace cogdrive::predict
