#include "cogdrive/model/model_predictor.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <numeric>
#include <sstream>

#include "cogdrive/core/error.h"
#include "cogdrive/model/batch.h"
#include "cogdrive/model/checkpoint.h"
#include "cogdrive/model/synthetic_scene.h"
#include "cogdrive/model/threads.h"
#include "cogdrive/predict/baselines.h"

namespace cogdrive::model {

struct ModelPredictor::Impl {
  LoadedModel model;
  torch::Device device{torch::kCPU};
  predict::ConstantVelocityPredictor fallback;
};

ModelPredictor::ModelPredictor(const ModelPredictorOptions& options) : impl_(std::make_unique<Impl>()) {
  if (options.threads > 0) SetComputeThreads(1);
  ConfigureCpuRuntime();  // malloc keeps activations' memory; denormals flushed (threads.h)
  impl_->device = ResolveDevice(options.device);
  impl_->model = LoadModel(options.checkpoint_path, impl_->device);
  if (options.threads > 0) impl_->model.net->SetCpuWorkers(options.threads);
  if (options.warm_up) {
    const auto& f = impl_->model.config.features;
    const Scenario scene = SyntheticScene(f.max_agents, f.max_lanes, /*seed=*/1, f.history_steps, f.future_steps);
    predict::PredictionRequest request;
    request.scenario = &scene;
    request.current_step = f.history_steps - 1;
    request.horizon_steps = f.future_steps;
    for (const Track& t : scene.tracks) request.track_ids.push_back(t.id);
    for (int pass = 0; pass < 2; ++pass) Predict(request);
  }
}

ModelPredictor::~ModelPredictor() = default;

int ModelPredictor::future_steps() const { return impl_->model.config.features.future_steps; }
int ModelPredictor::num_modes() const { return static_cast<int>(impl_->model.config.net.modes()); }
int64_t ModelPredictor::num_parameters() const { return CountParameters(*impl_->model.net); }

std::string ModelPredictor::TimingMismatch(const Scenario& s) const {
  const auto& f = impl_->model.config.features;
  const int future = s.num_timesteps - s.num_observed;
  if (s.num_observed >= f.history_steps && future >= f.future_steps && std::abs(s.dt_s - 0.1) <= 1e-3) return {};
  std::ostringstream m;
  m << "the model was trained on " << f.history_steps << " observed + " << f.future_steps
    << " future steps at 0.1 s; scene " << s.id << " has " << s.num_observed << " + " << future << " at "
    << s.dt_s << " s: its forecasts are outside the training distribution";
  return m.str();
}

JointForecast ModelPredictor::Predict(const predict::PredictionRequest& request) {
  return PredictBatch({request}).front();
}

namespace {

void CheckRequest(const predict::PredictionRequest& r, int future_steps) {
  if (!r.scenario) throw Error("prediction request: no scenario");
  const Scenario& s = *r.scenario;
  if (r.current_step < 0 || r.current_step >= s.num_timesteps)
    throw Error("prediction request for scenario " + s.id + ": current_step " +
                std::to_string(r.current_step) + " outside [0, " + std::to_string(s.num_timesteps) + ")");
  if (r.horizon_steps < 1 || r.horizon_steps > future_steps)
    throw Error("prediction request for scenario " + s.id + ": horizon_steps " +
                std::to_string(r.horizon_steps) + " outside [1, " + std::to_string(future_steps) +
                "] (the model's horizon)");
  if (std::abs(s.dt_s - 0.1) > 1e-3)
    throw Error("prediction request for scenario " + s.id + ": the model runs at dt 0.1 s, scene has " +
                std::to_string(s.dt_s));
}

// Own probabilities of an agent whose K modes are one and the same future: all on mode 0.
std::vector<double> OneFuture(int64_t K) {
  std::vector<double> p(static_cast<size_t>(K), 0.0);
  p[0] = 1.0;
  return p;
}

// With per-agent probabilities, mode k of every agent becomes its k-th most probable own
// mode, and the joint probability of mode k the k-th largest of the centre's (the ego's)
// probabilities, which are its own: rank-aligned joint futures, the lane-following
// baseline's convention. Marginal modes are not joint futures by index, so the alignment by
// rank is what a consumer of joint modes (the planner's branches) can use.
void RankAlignModes(JointForecast* jf) {
  for (AgentForecastTrack& a : jf->agents) {
    if (a.mode_probabilities.empty()) continue;
    std::vector<size_t> order(a.modes.size());
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(),
                     [&](size_t i, size_t j) { return a.mode_probabilities[i] > a.mode_probabilities[j]; });
    std::vector<std::vector<ForecastState>> modes;
    std::vector<double> p;
    for (size_t i : order) modes.push_back(std::move(a.modes[i])), p.push_back(a.mode_probabilities[i]);
    a.modes = std::move(modes);
    a.mode_probabilities = std::move(p);
  }
  std::stable_sort(jf->mode_probabilities.begin(), jf->mode_probabilities.end(), std::greater<double>());
}

}  // namespace

std::vector<JointForecast> ModelPredictor::PredictBatch(const std::vector<predict::PredictionRequest>& requests) {
  if (requests.empty()) return {};
  const ModelConfig& cfg = impl_->model.config;
  std::vector<features::SceneFeatures> feats;
  feats.reserve(requests.size());
  for (const auto& r : requests) {
    CheckRequest(r, cfg.features.future_steps);
    std::vector<std::string> required = r.track_ids;
    if (required.empty())
      for (const auto& t : r.scenario->tracks)
        if (r.current_step < static_cast<int>(t.states.size()) && t.states[r.current_step].valid)
          required.push_back(t.id);
    feats.push_back(features::ExtractSceneFeatures(*r.scenario, r.current_step, cfg.features, required, r.ego_id));
  }
  std::vector<const features::SceneFeatures*> ptrs;
  for (const auto& f : feats) ptrs.push_back(&f);

  NetOutput out;
  {
    torch::InferenceMode guard;
    out = impl_->model.net->forward(Collate(ptrs).To(impl_->device));
  }
  auto positions = out.positions.to(torch::kCPU, torch::kFloat32).contiguous();  // [B, A, K, T, 2]
  auto scales = out.scales.to(torch::kCPU, torch::kFloat32).contiguous();
  auto yaw = out.yaw.to(torch::kCPU, torch::kFloat32).contiguous();              // [B, A, K, T]
  auto probs = torch::softmax(out.mode_logits.to(torch::kCPU, torch::kFloat64), -1).contiguous();  // [B, K]
  torch::Tensor agent_probs;  // [B, A, K] per-agent probabilities (model.agent_scores), else undefined
  if (out.agent_logits.defined())
    agent_probs = torch::softmax(out.agent_logits.to(torch::kCPU, torch::kFloat64), -1).contiguous();
  const int64_t A = positions.size(1), K = positions.size(2), T = positions.size(3);
  const float* pp = positions.data_ptr<float>();
  const float* sp = scales.data_ptr<float>();
  // Variance per axis: 2 b^2 (Laplace) or sigma^2 (Gaussian); covariance rho sx sy of the
  // correlated Gaussian.
  const double var_factor = cfg.net.output_distribution() == "laplace" ? 2.0 : 1.0;
  torch::Tensor rho;
  if (out.correlation.defined()) rho = out.correlation.to(torch::kCPU, torch::kFloat32).contiguous();
  const float* rp = rho.defined() ? rho.data_ptr<float>() : nullptr;
  const float* yp = yaw.data_ptr<float>();

  std::vector<JointForecast> result;
  for (size_t b = 0; b < requests.size(); ++b) {
    const auto& r = requests[b];
    const auto& f = feats[b];
    JointForecast jf;
    jf.dt_s = r.scenario->dt_s;
    jf.origin_step = r.current_step;
    jf.mode_probabilities.assign(probs.data_ptr<double>() + b * K, probs.data_ptr<double>() + (b + 1) * K);
    std::vector<std::string> ids = r.track_ids;
    if (ids.empty()) ids = f.agent_ids;
    for (const auto& id : ids) {
      const Track* track = r.scenario->FindTrack(id);
      if (!track) throw Error("prediction request for scenario " + r.scenario->id + ": no track '" + id + "'");
      AgentForecastTrack at = ForecastTrackFor(*track);  // the checks' box (AV2 gives none)
      auto it = std::find(f.agent_ids.begin(), f.agent_ids.end(), id);
      if (it == f.agent_ids.end()) {
        // Not valid at the current step: constant velocity from its last valid state.
        predict::PredictionRequest one = r;
        one.track_ids = {id};
        JointForecast cv = impl_->fallback.Predict(one);
        at.modes.assign(K, cv.agents.at(0).modes.at(0));
        if (agent_probs.defined()) at.mode_probabilities = OneFuture(K);
        jf.agents.push_back(std::move(at));
        continue;
      }
      const int64_t a = it - f.agent_ids.begin();
      const Pose2& pose = f.agent_poses[a];
      const double c = std::cos(pose.heading), s = std::sin(pose.heading);
      at.modes.resize(K);
      if (IsStationaryType(track->type)) {
        // Objects that do not move by their type stay where they are, as the baselines hold
        // them (the model was trained on generated scenes, which have none).
        const AgentState& now = track->states[r.current_step];
        for (auto& mode : at.modes) {
          mode.assign(r.horizon_steps, ForecastState{now.x, now.y, now.heading, 0.04, 0.0, 0.04});
        }
        if (agent_probs.defined()) at.mode_probabilities = OneFuture(K);
        jf.agents.push_back(std::move(at));
        continue;
      }
      if (agent_probs.defined()) {
        const double* ap = agent_probs.data_ptr<double>() + (b * A + a) * K;
        at.mode_probabilities.assign(ap, ap + K);  // a softmax in double: sums to 1
      }
      for (int64_t k = 0; k < K; ++k) {
        auto& mode = at.modes[k];
        mode.resize(r.horizon_steps);
        for (int t = 0; t < r.horizon_steps; ++t) {
          const int64_t i = ((b * A + a) * K + k) * T + t;
          const Vec2 p = pose.ToParent({pp[2 * i], pp[2 * i + 1]});
          const double vx = var_factor * sp[2 * i] * sp[2 * i], vy = var_factor * sp[2 * i + 1] * sp[2 * i + 1];
          const double cxy = rp ? rp[i] * sp[2 * i] * sp[2 * i + 1] : 0.0;
          ForecastState& st = mode[t];
          st.x = p.x;
          st.y = p.y;
          st.heading = WrapAngle(pose.heading + yp[i]);
          // R Sigma R' with R the agent frame's rotation.
          st.cov_xx = c * c * vx - 2.0 * c * s * cxy + s * s * vy;
          st.cov_xy = c * s * (vx - vy) + (c * c - s * s) * cxy;
          st.cov_yy = s * s * vx + 2.0 * c * s * cxy + c * c * vy;
        }
      }
      jf.agents.push_back(std::move(at));
    }
    if (agent_probs.defined()) RankAlignModes(&jf);
    result.push_back(std::move(jf));
  }
  return result;
}

void RegisterModelPredictor() {
  predict::RegisterCheckpointFactory([](const predict::PredictorSpec& spec) -> std::unique_ptr<predict::Predictor> {
    return std::make_unique<ModelPredictor>(ModelPredictorOptions{spec.checkpoint, spec.device, spec.threads});
  });
}

}  // namespace cogdrive::model
