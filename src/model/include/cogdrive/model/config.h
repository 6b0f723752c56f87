// cogdrive/model/config.h — the model's part of an experiment config (JSON): sections
// "features", "model" and "loss", validated on load. Every key is optional (defaults are the
// Options' in-class defaults); an unknown key, a wrong type or an out-of-range value throws
// cogdrive::ConfigError whose key is the dotted path, e.g. "model.heads: expected >= 1 and
// to divide hidden". The resolved config (every key with its value) is what checkpoints and
// run folders store, so a model can be rebuilt from its checkpoint alone.
#pragma once

#include <nlohmann/json.hpp>

#include <set>
#include <string>

#include "cogdrive/core/error.h"
#include "cogdrive/features/scene_features.h"
#include "cogdrive/model/loss.h"
#include "cogdrive/model/network.h"

namespace cogdrive::model {

struct ModelConfig {
  features::FeatureOptions features;
  CogDriveNetOptions net;
  LossOptions loss;
};

// Reads the sections "features", "model" (with "type": "cogdrive", the only model type) and
// "loss" of `config`; other top-level keys are left to the caller. model.future_steps must
// equal features.future_steps and loss.mode_threshold_rad defaults to
// features.interaction.threshold_rad.
ModelConfig ParseModelConfig(const nlohmann::json& config);
// The resolved sections {"features": ..., "model": ..., "loss": ...}.
nlohmann::ordered_json ToJson(const ModelConfig& config);

// Strict reader of one JSON object: Get() each known key, then Finish() rejects the rest.
class ConfigSection {
 public:
  // Throws ConfigError(prefix, "expected an object") unless j is an object (or null: empty).
  ConfigSection(const nlohmann::json& j, std::string prefix);
  bool Has(const std::string& key) const;
  void Get(const std::string& key, double* out);
  void Get(const std::string& key, int* out);
  void Get(const std::string& key, int64_t* out);
  void Get(const std::string& key, bool* out);
  void Get(const std::string& key, std::string* out);
  // The sub-object (null when absent), marked as used.
  const nlohmann::json& Child(const std::string& key);
  const nlohmann::json& Raw(const std::string& key);  // marks the key used; null when absent
  std::string Key(const std::string& key) const { return prefix_.empty() ? key : prefix_ + "." + key; }
  // Throws ConfigError naming the first key that no Get() asked for.
  void Finish() const;

 private:
  const nlohmann::json* find(const std::string& key);
  nlohmann::json empty_ = nlohmann::json::object();
  const nlohmann::json& j_;
  std::string prefix_;
  std::set<std::string> used_;
};

// Turns an IsValid() reason "field: rule" into ConfigError("prefix.field", "rule").
[[noreturn]] void ThrowInvalid(const std::string& prefix, const std::string& why);

}  // namespace cogdrive::model
