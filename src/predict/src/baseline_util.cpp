#include "baseline_util.h"

#include <algorithm>
#include <cmath>

#include "cogdrive/core/error.h"

namespace cogdrive::predict::detail {

void CheckRequest(const PredictionRequest& request) {
  if (request.scenario == nullptr) throw Error("prediction request: no scenario");
  const Scenario& s = *request.scenario;
  if (request.current_step < 0 || request.current_step >= s.num_timesteps)
    throw Error("prediction request for scenario " + s.id + ": current_step " +
                std::to_string(request.current_step) + " outside [0, " +
                std::to_string(s.num_timesteps) + ")");
  if (request.horizon_steps < 1)
    throw Error("prediction request for scenario " + s.id + ": horizon_steps must be >= 1, got " +
                std::to_string(request.horizon_steps));
  if (!(s.dt_s > 0)) throw Error("prediction request for scenario " + s.id + ": dt_s must be > 0");
}

std::vector<const Track*> RequestedTracks(const PredictionRequest& request) {
  const Scenario& s = *request.scenario;
  const int c = request.current_step;
  std::vector<const Track*> out;
  if (request.track_ids.empty()) {
    for (const Track& t : s.tracks)
      if (c < static_cast<int>(t.states.size()) && t.states[c].valid) out.push_back(&t);
    return out;
  }
  for (const std::string& id : request.track_ids) {
    const Track* t = s.FindTrack(id);
    if (t == nullptr) throw Error("prediction request for scenario " + s.id + ": no track '" + id + "'");
    bool any = false;
    for (int k = std::min(c, static_cast<int>(t->states.size()) - 1); k >= 0 && !any; --k)
      any = t->states[k].valid;
    if (!any)
      throw Error("prediction request for scenario " + s.id + ": track '" + id +
                  "' has no valid state at or before step " + std::to_string(c));
    out.push_back(t);
  }
  return out;
}

StartState EstimateStart(const Track& track, int current_step, double dt_s) {
  int last = -1, before = -1;
  for (int k = std::min(current_step, static_cast<int>(track.states.size()) - 1); k >= 0; --k) {
    if (!track.states[k].valid) continue;
    if (last < 0) {
      last = k;
    } else {
      before = k;
      break;
    }
  }
  COGDRIVE_CHECK(last >= 0, "EstimateStart needs a valid state (RequestedTracks checks it)");
  const AgentState& st = track.states[last];
  StartState out;
  out.position = st.position();
  out.heading = st.heading;
  out.gap_s = (current_step - last) * dt_s;
  if (std::isfinite(st.vx) && std::isfinite(st.vy)) {
    out.velocity = {st.vx, st.vy};
  } else if (before >= 0) {
    out.velocity = (1.0 / ((last - before) * dt_s)) * (st.position() - track.states[before].position());
  }
  out.speed = Norm(out.velocity);
  return out;
}

double MotionHeading(const StartState& start, double min_speed_mps) {
  return start.speed >= min_speed_mps ? std::atan2(start.velocity.y, start.velocity.x) : start.heading;
}

void SetCovariance(double tau_s, double heading, const UncertaintyOptions& o, ForecastState* state) {
  const double t2 = tau_s * tau_s;
  const double sl = o.sigma0_m + o.long_growth_m_per_s2 * t2;
  const double sc = o.sigma0_m + o.lat_growth_m_per_s2 * t2;
  const double c = std::cos(heading), s = std::sin(heading);
  // R diag(sl^2, sc^2) R^T with R the rotation by `heading`.
  state->cov_xx = c * c * sl * sl + s * s * sc * sc;
  state->cov_yy = s * s * sl * sl + c * c * sc * sc;
  state->cov_xy = c * s * (sl * sl - sc * sc);
}

double Travelled(double v0, double a, double v_max, double t) {
  v0 = std::clamp(v0, 0.0, v_max);
  if (t <= 0) return 0.0;
  if (a == 0) return v0 * t;
  // Time until the speed reaches its bound (0 when braking, v_max when accelerating).
  const double bound = a < 0 ? 0.0 : v_max;
  const double t_hit = (bound - v0) / a;  // >= 0
  if (t <= t_hit) return v0 * t + 0.5 * a * t * t;
  return v0 * t_hit + 0.5 * a * t_hit * t_hit + bound * (t - t_hit);
}

}  // namespace cogdrive::predict::detail
