// cogdrive/predict/route_completion.h — a predictor's modes completed with the map's routes:
// for every forecast agent, the M least probable modes (never its most probable one) are
// replaced by the most probable
// lane-following modes whose endpoint is farther than a threshold from every mode's endpoint
// (a route the predictor has no mode for, e.g. a turn). A replaced mode keeps its
// probability, so the probabilities still sum to 1 and the joint modes stay joint. The
// planning ego's own modes (PredictionRequest::ego_id) are left as they are: its route is
// the planner's.
//
// docs/MODEL.md §7 (offline study) and §11 (closed loop). Frames and units as the forecast's
// (cogdrive/core/forecast.h): map frame, metres, seconds.
#pragma once

#include <memory>
#include <string>

#include "cogdrive/predict/predictor.h"

namespace cogdrive::predict {

// PredictorSpec::routes; the CLI's --route-modes / --route-threshold.
struct RouteCompletionOptions {
  int modes = 0;             // M: at most this many modes per agent replaced; 0 = off
  double threshold_m = 1.0;  // a route replaces a mode only when its endpoint is farther than
                             // this from every mode's endpoint (m)
  bool enabled() const { return modes > 0; }
  // False with *why naming the field when out of range (modes >= 0, threshold finite, >= 0).
  bool IsValid(std::string* why) const;
};

// `base` completed with the routes of a lane-following predictor (default options). Name():
// base's name + "+routes". Throws ConfigError("--route-modes", ...) on invalid options.
std::unique_ptr<Predictor> WithLaneRoutes(std::unique_ptr<Predictor> base, const RouteCompletionOptions& options);

// The completion itself, on forecasts of the same agents' futures (routes: lane-following's
// forecast over the same steps; agents it lacks, or whose step count differs, stay as they
// are). Exposed for tests.
void CompleteWithRoutes(const JointForecast& routes, const RouteCompletionOptions& options,
                        const std::string& ego_id, JointForecast* forecast);

}  // namespace cogdrive::predict
