// cogdrive/predict/scene_prediction.h — one scene forecast at its last observed step, with the
// interaction mode of each of the focal's labelled neighbours that the most probable joint
// future realises (what `cogdrive predict` draws and prints).
//
// Example:
//   predict::ScenePrediction p = predict::PredictScene(scene, *predictor, "", {});
//   std::cout << p.BriefReport() << "\n" << p.LabelReport();
#pragma once

#include <string>
#include <vector>

#include "cogdrive/core/forecast.h"
#include "cogdrive/core/interaction_mode.h"
#include "cogdrive/core/scenario.h"
#include "cogdrive/predict/predictor.h"

namespace cogdrive::predict {

struct ScenePrediction {
  int current_step = 0;   // the scene's last observed step (the forecast's origin)
  std::string ego_id;     // the track the forecast is conditioned on; empty: the focal's
  std::string focal_id;   // the scene's focal track
  JointForecast forecast; // every agent, K joint modes, in the scene's (map) frame, metres
  int best_mode = 0;      // the most probable joint mode (the first of equal ones)
  // The labels (core/interaction_mode.h) of the scene with its future replaced by the best
  // mode, and of the scene's own future (empty when it has none).
  std::vector<InteractionLabel> predicted_labels;
  std::vector<InteractionLabel> true_labels;

  // "A agents, K joint modes, best mode p = P, conditioned on the ego ID" (or "the focal ID").
  std::string BriefReport() const;
  // The picture's title: "SCENARIO  PREDICTOR: K=6 joint futures, best p=0.42".
  std::string Title(const std::string& scenario_id, const std::string& predictor_name) const;
  // One line per predicted label: "  NEIGHBOUR: predicted MODE\n".
  std::string LabelReport() const;
};

// Forecasts `scene` at its last observed step, conditioned on `ego_id`, else the scene's ego
// track when it is valid there, else (empty) the focal. The horizon: the scene's future
// steps (60 when it has none), capped at the predictor's maximum. Labels as `interaction`
// says. Throws what the predictor throws.
ScenePrediction PredictScene(const Scenario& scene, Predictor& predictor, const std::string& ego_id,
                             const InteractionModeOptions& interaction);

// `scene` up to `current_step`, its future replaced by mode `mode` of `forecast` (made at
// current_step): agents the forecast covers get its positions and headings (no velocities),
// the others none; the scene ends with the forecast.
Scenario WithForecastFuture(const Scenario& scene, int current_step, const JointForecast& forecast, int mode);

}  // namespace cogdrive::predict
