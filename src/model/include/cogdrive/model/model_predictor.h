// cogdrive/model/model_predictor.h — the trained CogDrive network behind the plain
// predict::Predictor interface (this header includes no LibTorch).
//
// Example:
//   cogdrive::model::ModelPredictor predictor({.checkpoint_path = "runs/x/checkpoint.pt"});
//   cogdrive::predict::PredictionRequest req{&scene, scene.num_observed - 1, {}, 60};
//   cogdrive::JointForecast f = predictor.Predict(req);   // K = 6 joint modes
//
// Every agent valid at the current step enters the scene as a token (requested ones
// regardless of the training crop); the K modes are joint across agents. A requested track
// that is not valid at the current step (seen earlier only) cannot be a token: it gets the
// constant-velocity baseline's forecast repeated in every mode. Covariances come from the
// mixture's scales (model.output_distribution: Laplace b, variance 2 b^2, or Gaussian sigma,
// variance sigma^2, along each of the agent-frame axes, rotated into the map frame). The network predicts `future_steps()` steps at 10 Hz; requests for a
// shorter horizon are truncated, longer ones and other time steps are errors.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "cogdrive/predict/predictor.h"

namespace cogdrive::model {

struct ModelPredictorOptions {
  std::string checkpoint_path;  // a checkpoint written by `cogdrive train`
  std::string device = "cpu";   // "cpu" or "cuda[:N]"
  // CPU threads of one forward pass: the network's row blocks (CogDriveNet::SetCpuWorkers),
  // with torch's intra-op pool and OpenBLAS at 1 thread each (model/threads.h). 0 = leave the
  // pools as they are and run one block.
  int threads = 0;
  // At load, two untimed forward passes on a synthetic scene at the feature crop's limits
  // (SyntheticScene: max_agents agents, max_lanes lanes): LibTorch's first-call set-up and
  // the heap's growth to that size happen here, not in the first closed-loop cycles (which
  // took 14-28 ms against 7 ms without it, docs/PLANNER.md *Timing*). About 40 ms at load.
  bool warm_up = true;
};

class ModelPredictor : public predict::Predictor {
 public:
  // Throws cogdrive::Error when the checkpoint cannot be loaded, ConfigError for a bad device.
  explicit ModelPredictor(const ModelPredictorOptions& options);
  ~ModelPredictor() override;

  std::string Name() const override { return "cogdrive"; }
  JointForecast Predict(const predict::PredictionRequest& request) override;
  // Several scenes in one forward pass (same results as one by one, within float rounding).
  std::vector<JointForecast> PredictBatch(const std::vector<predict::PredictionRequest>& requests);

  int future_steps() const;
  int MaxHorizonSteps() const override { return future_steps(); }
  // The model was trained on history_steps observed + future_steps future steps at 0.1 s: a
  // scene observed for fewer steps, or with a shorter future, does not fit (an AV2-timed model
  // on INTERACTION's 1 s + 3 s).
  std::string TimingMismatch(const Scenario& scenario) const override;
  int num_modes() const;
  int64_t num_parameters() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Registers ModelPredictor as predict's checkpoint factory (predict::MakePredictor of a
// PredictorSpec naming a .pt file); call once at start-up in programs built with the model.
void RegisterModelPredictor();

}  // namespace cogdrive::model
