#include "cogdrive/core/forecast.h"

#include <cmath>
#include <cstddef>

#include "cogdrive/core/geometry.h"
#include "cogdrive/core/scenario.h"

namespace cogdrive {

AgentForecastTrack ForecastTrackFor(const Track& track) {
  AgentForecastTrack f;
  f.id = track.id;
  const BoxSize box = AgentBoxSize(track);
  f.length_m = box.length_m;
  f.width_m = box.width_m;
  return f;
}

namespace {
bool Fail(std::string* why, const std::string& msg) {
  if (why) *why = msg;
  return false;
}
}  // namespace

ForecastState InterpolateSteps(const std::vector<ForecastState>& states, double dt_s, double t_s) {
  const double f = t_s / dt_s - 1.0;  // fractional step index
  if (f <= 0.0) return states.front();
  const size_t i = static_cast<size_t>(f);
  if (i + 1 >= states.size()) return states.back();
  const double u = f - static_cast<double>(i);
  const ForecastState& a = states[i];
  const ForecastState& b = states[i + 1];
  ForecastState s;
  s.x = a.x + u * (b.x - a.x);
  s.y = a.y + u * (b.y - a.y);
  s.heading = WrapAngle(a.heading + u * WrapAngle(b.heading - a.heading));
  s.cov_xx = a.cov_xx + u * (b.cov_xx - a.cov_xx);
  s.cov_xy = a.cov_xy + u * (b.cov_xy - a.cov_xy);
  s.cov_yy = a.cov_yy + u * (b.cov_yy - a.cov_yy);
  return s;
}

Vec2 InterpolatePosition(const std::vector<ForecastState>& states, double dt_s, double t_s) {
  const double f = t_s / dt_s - 1.0;
  if (f <= 0.0) return {states.front().x, states.front().y};
  const size_t i = static_cast<size_t>(f);
  if (i + 1 >= states.size()) return {states.back().x, states.back().y};
  const double u = f - static_cast<double>(i);
  const ForecastState& a = states[i];
  const ForecastState& b = states[i + 1];
  return {a.x + u * (b.x - a.x), a.y + u * (b.y - a.y)};
}

ForecastState JointForecast::At(int agent, int mode, double t_s) const {
  return InterpolateSteps(agents[agent].modes[mode], dt_s, t_s);
}

bool JointForecast::IsValid(std::string* why) const {
  if (!(dt_s > 0) || !std::isfinite(dt_s)) return Fail(why, "dt_s: must be finite and > 0");
  const int k = NumModes();
  double sum = 0.0;
  for (double p : mode_probabilities) {
    if (!(p >= 0) || !std::isfinite(p))
      return Fail(why, "mode_probabilities: must be finite and >= 0");
    sum += p;
  }
  if (!agents.empty() && std::abs(sum - 1.0) > 1e-6)
    return Fail(why, "mode_probabilities: must sum to 1 (within 1e-6)");
  const int t = NumSteps();
  for (size_t a = 0; a < agents.size(); ++a) {
    const AgentForecastTrack& ag = agents[a];
    const std::string at = "agents[" + std::to_string(a) + "]";
    if (!(ag.length_m > 0) || !(ag.width_m > 0) || !std::isfinite(ag.length_m) ||
        !std::isfinite(ag.width_m))
      return Fail(why, at + ".length_m/width_m: must be finite and > 0");
    if (static_cast<int>(ag.modes.size()) != k)
      return Fail(why, at + ".modes: expected " + std::to_string(k) + " modes");
    if (!ag.mode_probabilities.empty()) {
      if (static_cast<int>(ag.mode_probabilities.size()) != k)
        return Fail(why, at + ".mode_probabilities: expected " + std::to_string(k) + " (one per mode) or none");
      double own = 0.0;
      for (double p : ag.mode_probabilities) {
        if (!(p >= 0) || !std::isfinite(p)) return Fail(why, at + ".mode_probabilities: must be finite and >= 0");
        own += p;
      }
      if (std::abs(own - 1.0) > 1e-6) return Fail(why, at + ".mode_probabilities: must sum to 1 (within 1e-6)");
    }
    for (const auto& mode : ag.modes) {
      if (static_cast<int>(mode.size()) != t || t == 0)
        return Fail(why, at + ".modes: every mode needs the same number (> 0) of steps");
      for (const ForecastState& s : mode) {
        if (!std::isfinite(s.x) || !std::isfinite(s.y) || !std::isfinite(s.heading) ||
            !std::isfinite(s.cov_xx) || !std::isfinite(s.cov_xy) || !std::isfinite(s.cov_yy))
          return Fail(why, at + ".modes: non-finite state");
        if (s.cov_xx < 0 || s.cov_yy < 0 || s.cov_xy * s.cov_xy > s.cov_xx * s.cov_yy + 1e-12)
          return Fail(why, at + ".modes: covariance not positive semidefinite");
      }
    }
  }
  return true;
}

}  // namespace cogdrive
