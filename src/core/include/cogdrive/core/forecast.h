// cogdrive/core/forecast.h — a joint multimodal forecast: what every predictor produces and
// what evaluation, planning and simulation consume. Plain C++ (no LibTorch).
//
// Frame and units: the scenario's map frame, metres, radians, seconds. Step t of a mode is
// the state at time (t + 1) * dt_s after the forecast's origin step (the last observed
// step), i.e. future steps only.
// Joint modes: mode k of every agent together is one joint future with probability
// mode_probabilities[k] (so joint metrics such as minJointFDE are meaningful).
#pragma once

#include <string>
#include <vector>

#include "cogdrive/core/geometry.h"

namespace cogdrive {

// One predicted state: mean pose and 2x2 position covariance (m^2).
struct ForecastState {
  double x = 0.0, y = 0.0, heading = 0.0;
  double cov_xx = 0.0, cov_xy = 0.0, cov_yy = 0.0;
};

struct AgentForecastTrack {
  std::string id;           // the scenario's track id
  double length_m = 4.5;    // box size used by planners and collision checks; predictors
  double width_m = 1.8;     // set it with ForecastTrackFor (the checks' AgentBoxSize)
  std::vector<std::vector<ForecastState>> modes;  // [K][T]
  // This agent's own (marginal) probability of each of its modes being its best, [K]
  // summing to 1; empty = the joint mode_probabilities (the baselines, joint-only models).
  // Marginal scores (docs/PREDICTION.md) say which of an agent's modes fits it, whatever the
  // other agents do; the joint ones weigh joint futures (planning branches, joint metrics).
  std::vector<double> mode_probabilities;
  // mode_probabilities when set, else `joint`.
  const std::vector<double>& Probabilities(const std::vector<double>& joint) const {
    return mode_probabilities.empty() ? joint : mode_probabilities;
  }
};

struct Track;
// An empty forecast track for `track`: its id and the box every check uses (AgentBoxSize,
// core/scenario.h: the data's size, else its type's; Argoverse 2 gives none).
AgentForecastTrack ForecastTrackFor(const Track& track);

// The state of one mode's steps (step t at (t + 1) * dt_s) at t_s: linear interpolation,
// heading along the shorter arc, the nearest step held before the first and after the last.
// `states` must not be empty.
ForecastState InterpolateSteps(const std::vector<ForecastState>& states, double dt_s, double t_s);
// Its position only (the same x, y, bit for bit, without the heading and covariance).
Vec2 InterpolatePosition(const std::vector<ForecastState>& states, double dt_s, double t_s);

struct JointForecast {
  double dt_s = 0.1;
  int origin_step = 0;                     // scenario step the forecast starts from
  std::vector<double> mode_probabilities;  // [K], >= 0, summing to 1 (within 1e-6)
  std::vector<AgentForecastTrack> agents;

  int NumModes() const { return static_cast<int>(mode_probabilities.size()); }
  int NumSteps() const {
    return agents.empty() || agents[0].modes.empty() ? 0 : static_cast<int>(agents[0].modes[0].size());
  }
  const AgentForecastTrack* Find(const std::string& id) const {
    for (const auto& a : agents)
      if (a.id == id) return &a;
    return nullptr;
  }
  // Mean and covariance of agent `agent`, mode `mode` at t_s seconds after the origin
  // (step t sits at (t + 1) * dt_s): linear interpolation between steps, heading along the
  // shorter arc; before the first step and after the last the nearest step is held.
  // Indices must be in range (checked by IsValid, not here).
  ForecastState At(int agent, int mode, double t_s) const;
  // Structure and values: dt_s > 0; probabilities finite, >= 0 and summing to 1 within 1e-6
  // (when there are agents); every agent has K modes of the same T > 0 steps (and, if set,
  // K own probabilities that sum to 1 the same way), finite states,
  // positive finite box sizes and positive semidefinite covariances. On failure *why names
  // the field ("agents[2].modes: ...").
  bool IsValid(std::string* why) const;
};

}  // namespace cogdrive
