// cogdrive/predict/predictor.h — the one interface every forecaster implements: the learned
// CogDrive model (LibTorch, in src/model), and the built-in baselines (constant velocity,
// lane following). Evaluation, planning and simulation only ever see this interface.
//
// Example:
//   auto predictor = cogdrive::predict::MakePredictor("constant-velocity");
//   cogdrive::predict::PredictionRequest request{&scenario, scenario.num_observed - 1, {}, 60, {}};
//   cogdrive::JointForecast forecast = predictor->Predict(request);
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "cogdrive/core/forecast.h"
#include "cogdrive/core/scenario.h"

namespace cogdrive::predict {

struct PredictionRequest {
  const Scenario* scenario = nullptr;
  // The last observed step: only states at steps <= current_step may be used.
  int current_step = 0;
  // Tracks to forecast; empty = every track valid at current_step.
  std::vector<std::string> track_ids;
  int horizon_steps = 60;  // future steps to produce (at the scenario's dt)
  // The planning ego the forecast is conditioned on: a learned model centres the scene on it
  // and builds its modality queries from it and each neighbour. Empty = the scene's focal
  // track (else its ego). The baselines ignore it.
  std::string ego_id{};
};

class Predictor {
 public:
  virtual ~Predictor() = default;
  virtual std::string Name() const = 0;
  // Throws cogdrive::Error on malformed requests (no scenario, step out of range).
  virtual JointForecast Predict(const PredictionRequest& request) = 0;
  // The longest horizon this predictor produces (steps); 0 = any. A learned model predicts a
  // fixed number of steps: consumers that want more (a planner) ask for this many and hold
  // the last predicted state (JointForecast::At does).
  virtual int MaxHorizonSteps() const { return 0; }
  // Why `scenario`'s timing does not fit this predictor (a learned model trained on another
  // observed window, horizon or step), empty when it fits. The forecasts are still made;
  // callers warn (eval counts such scenes).
  virtual std::string TimingMismatch(const Scenario& /*scenario*/) const { return {}; }
};

// The horizon a request for `wanted` steps may ask of `predictor`: at most its
// MaxHorizonSteps (when > 0). The one clamp: consumers hold the last state beyond it.
int ClampHorizon(const Predictor& predictor, int wanted);

// Which predictor to make, as every command and binding names one: a registered name, or a
// learned model's checkpoint with the model's device and threads.
struct PredictorSpec {
  std::string name;           // "lane-following", "constant-velocity" (when no checkpoint)
  std::string checkpoint;     // a model checkpoint (`cogdrive train`); wins over name
  std::string device = "cpu"; // the model's: "cpu" or "cuda[:N]"
  int threads = 2;            // the model's CPU threads per forward pass (0: leave torch's pools)
};
// A checkpoint goes to the registered checkpoint factory (the model library's,
// model::RegisterModelPredictor; ConfigError("--model", "no model support in this build")
// without one); a name to MakePredictor(name).
std::unique_ptr<Predictor> MakePredictor(const PredictorSpec& spec);
using CheckpointFactory = std::function<std::unique_ptr<Predictor>(const PredictorSpec&)>;
void RegisterCheckpointFactory(CheckpointFactory factory);
bool CheckpointsSupported();  // a checkpoint factory is registered

// Registry of predictors by name. Built in: "constant-velocity" (K = 1) and
// "lane-following" (K = 6), with default options (cogdrive/predict/baselines.h).
// Throws ConfigError("predictor", ...) listing the known names for an unknown one.
std::unique_ptr<Predictor> MakePredictor(const std::string& name);
// Known names, sorted.
std::vector<std::string> PredictorNames();
// Adds (or replaces) a named factory, e.g. the learned model's. Not thread-safe: register
// at start-up, before predictors are made.
using PredictorFactory = std::function<std::unique_ptr<Predictor>()>;
void RegisterPredictor(const std::string& name, PredictorFactory factory);

}  // namespace cogdrive::predict
