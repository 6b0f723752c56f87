#include "cogdrive/predict/scene_prediction.h"

#include <algorithm>
#include <sstream>

namespace cogdrive::predict {

std::string ScenePrediction::BriefReport() const {
  std::ostringstream out;
  out << forecast.agents.size() << " agents, " << forecast.NumModes() << " joint modes, best mode p = "
      << forecast.mode_probabilities[best_mode] << ", conditioned on "
      << (ego_id.empty() ? "the focal " + focal_id : "the ego " + ego_id);
  return out.str();
}

std::string ScenePrediction::Title(const std::string& scenario_id, const std::string& predictor_name) const {
  const double best_p = forecast.mode_probabilities.empty() ? 0.0 : forecast.mode_probabilities[best_mode];
  return scenario_id + "  " + predictor_name + ": K=" + std::to_string(forecast.NumModes()) +
         " joint futures, best p=" + std::to_string(best_p).substr(0, 4);
}

std::string ScenePrediction::LabelReport() const {
  std::string out;
  for (const auto& label : predicted_labels)
    out += "  " + label.neighbor_id + ": predicted " + InteractionModeName(label.mode) + "\n";
  return out;
}

Scenario WithForecastFuture(const Scenario& scene, int current_step, const JointForecast& forecast, int mode) {
  Scenario predicted = scene;
  predicted.num_timesteps = current_step + 1 + forecast.NumSteps();
  predicted.timestamps_ns.resize(std::min<size_t>(predicted.timestamps_ns.size(), predicted.num_timesteps));
  for (auto& track : predicted.tracks) {
    track.states.resize(predicted.num_timesteps);
    for (int t = current_step + 1; t < predicted.num_timesteps; ++t) track.states[t] = AgentState{};
    if (const AgentForecastTrack* f = forecast.Find(track.id)) {
      for (int t = 0; t < forecast.NumSteps(); ++t) {
        const ForecastState& st = f->modes[mode][t];
        AgentState& a = track.states[current_step + 1 + t];
        a.valid = true;
        a.x = st.x;
        a.y = st.y;
        a.heading = st.heading;
      }
    }
  }
  return predicted;
}

ScenePrediction PredictScene(const Scenario& scene, Predictor& predictor, const std::string& ego_id,
                             const InteractionModeOptions& interaction) {
  ScenePrediction out;
  out.current_step = scene.num_observed - 1;
  out.focal_id = scene.focal_track_id;
  const int current = out.current_step;
  PredictionRequest request{&scene, current, {}, scene.num_timesteps - scene.num_observed, {}};
  request.ego_id = ego_id;
  if (request.ego_id.empty())
    if (const Track* ego = scene.Ego(); ego && ego->ValidAt(current)) request.ego_id = ego->id;
  if (request.horizon_steps < 1) request.horizon_steps = 60;
  request.horizon_steps = ClampHorizon(predictor, request.horizon_steps);
  out.ego_id = request.ego_id;
  out.forecast = predictor.Predict(request);
  const JointForecast& forecast = out.forecast;
  for (int k = 1; k < forecast.NumModes(); ++k)
    if (forecast.mode_probabilities[k] > forecast.mode_probabilities[out.best_mode]) out.best_mode = k;
  // The scene with its future replaced by the most probable joint mode: its labels are the
  // predicted interaction modes.
  out.predicted_labels =
      ComputeInteractionLabels(WithForecastFuture(scene, current, forecast, out.best_mode), interaction);
  if (scene.num_timesteps > scene.num_observed) out.true_labels = ComputeInteractionLabels(scene, interaction);
  return out;
}

}  // namespace cogdrive::predict
