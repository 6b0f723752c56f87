// Shared pieces of the baseline predictors (private to src/predict).
#pragma once

#include <string>
#include <vector>

#include "cogdrive/core/forecast.h"
#include "cogdrive/core/scenario.h"
#include "cogdrive/predict/baselines.h"
#include "cogdrive/predict/predictor.h"

namespace cogdrive::predict::detail {

// Throws Error for a request without a scenario, a step outside [0, num_timesteps), a
// non-positive horizon or dt.
void CheckRequest(const PredictionRequest& request);

// The tracks to forecast, in request order (empty request: every track valid at the current
// step, in scenario order). Throws Error naming an unknown id or a track with no valid state
// at or before the current step.
std::vector<const Track*> RequestedTracks(const PredictionRequest& request);

// An agent's state at the start of the forecast.
struct StartState {
  Vec2 position;        // last valid position at or before the current step, m
  double heading = 0;   // its heading, rad
  Vec2 velocity;        // m/s (see baselines.h: velocity estimate)
  double speed = 0;     // |velocity|, m/s
  double gap_s = 0;     // time from that state to the current step, s
};
StartState EstimateStart(const Track& track, int current_step, double dt_s);

// Heading of the constant-velocity motion: velocity direction, or `start.heading` when slower
// than min_speed_mps.
double MotionHeading(const StartState& start, double min_speed_mps);

// Fills the position covariance of `state` (uncertainty model of baselines.h).
void SetCovariance(double tau_s, double heading, const UncertaintyOptions& options,
                   ForecastState* state);

// Distance travelled after t seconds from speed v0 under constant acceleration a, the speed
// clamped to [0, v_max] (v0 itself is clamped first).
double Travelled(double v0, double a, double v_max, double t);

}  // namespace cogdrive::predict::detail
