#include "cogdrive/predict/route_completion.h"

#include <algorithm>
#include <limits>
#include <cmath>
#include <numeric>
#include <utility>

#include "cogdrive/core/error.h"

namespace cogdrive::predict {

bool RouteCompletionOptions::IsValid(std::string* why) const {
  if (modes < 0) {
    *why = "modes: must be >= 0 (0 = off), got " + std::to_string(modes);
    return false;
  }
  if (!std::isfinite(threshold_m) || threshold_m < 0) {
    *why = "threshold_m: must be finite and >= 0";
    return false;
  }
  return true;
}

void CompleteWithRoutes(const JointForecast& routes, const RouteCompletionOptions& options,
                        const std::string& ego_id, JointForecast* forecast) {
  if (!options.enabled()) return;
  const int steps = forecast->NumSteps();
  for (AgentForecastTrack& agent : forecast->agents) {
    if (agent.id == ego_id || agent.modes.empty()) continue;
    const AgentForecastTrack* lanes = routes.Find(agent.id);
    if (lanes == nullptr || lanes->modes.empty() || static_cast<int>(lanes->modes[0].size()) != steps) continue;
    const std::vector<double>& p = agent.Probabilities(forecast->mode_probabilities);
    const std::vector<double>& q = lanes->Probabilities(routes.mode_probabilities);
    std::vector<int> replace(agent.modes.size()), order(lanes->modes.size());
    std::iota(replace.begin(), replace.end(), 0);
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(replace.begin(), replace.end(), [&](int a, int b) { return p[a] < p[b]; });
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return q[a] > q[b]; });
    int used = 0;
    for (int j : order) {
      // The most probable mode stays: at most K - 1 are replaced.
      if (used >= options.modes || used + 1 >= static_cast<int>(replace.size())) break;
      const ForecastState& end = lanes->modes[j].back();
      double nearest = std::numeric_limits<double>::infinity();
      for (const auto& mode : agent.modes)
        nearest = std::min(nearest, std::hypot(mode.back().x - end.x, mode.back().y - end.y));
      if (nearest <= options.threshold_m) continue;
      agent.modes[replace[used++]] = lanes->modes[j];
    }
  }
}

namespace {

class RouteCompletedPredictor : public Predictor {
 public:
  RouteCompletedPredictor(std::unique_ptr<Predictor> base, RouteCompletionOptions options)
      : base_(std::move(base)), lanes_(MakePredictor("lane-following")), options_(options) {}
  std::string Name() const override { return base_->Name() + "+routes"; }
  int MaxHorizonSteps() const override { return base_->MaxHorizonSteps(); }
  std::string TimingMismatch(const Scenario& scenario) const override { return base_->TimingMismatch(scenario); }
  JointForecast Predict(const PredictionRequest& request) override {
    JointForecast forecast = base_->Predict(request);
    if (forecast.agents.empty() || forecast.NumSteps() == 0) return forecast;
    PredictionRequest lanes = request;
    lanes.horizon_steps = forecast.NumSteps();
    lanes.track_ids.clear();
    for (const AgentForecastTrack& a : forecast.agents)
      if (a.id != request.ego_id) lanes.track_ids.push_back(a.id);
    if (lanes.track_ids.empty()) return forecast;
    CompleteWithRoutes(lanes_->Predict(lanes), options_, request.ego_id, &forecast);
    return forecast;
  }

 private:
  std::unique_ptr<Predictor> base_, lanes_;
  RouteCompletionOptions options_;
};

}  // namespace

std::unique_ptr<Predictor> WithLaneRoutes(std::unique_ptr<Predictor> base, const RouteCompletionOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw ConfigError("--route-modes", why);
  COGDRIVE_CHECK(base != nullptr, "WithLaneRoutes needs a predictor");
  if (!options.enabled()) return base;
  return std::make_unique<RouteCompletedPredictor>(std::move(base), options);
}

}  // namespace cogdrive::predict
