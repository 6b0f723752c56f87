#include <cmath>

#include "baseline_util.h"
#include "cogdrive/core/error.h"
#include "cogdrive/predict/baselines.h"

namespace cogdrive::predict {

bool UncertaintyOptions::IsValid(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (!(sigma0_m >= 0) || !std::isfinite(sigma0_m)) return fail("sigma0_m: must be finite and >= 0");
  if (!(long_growth_m_per_s2 >= 0) || !std::isfinite(long_growth_m_per_s2))
    return fail("long_growth_m_per_s2: must be finite and >= 0");
  if (!(lat_growth_m_per_s2 >= 0) || !std::isfinite(lat_growth_m_per_s2))
    return fail("lat_growth_m_per_s2: must be finite and >= 0");
  return true;
}

bool ConstantVelocityOptions::IsValid(std::string* why) const {
  if (!(min_speed_for_heading_mps >= 0) || !std::isfinite(min_speed_for_heading_mps)) {
    if (why) *why = "min_speed_for_heading_mps: must be finite and >= 0";
    return false;
  }
  std::string sub;
  if (!uncertainty.IsValid(&sub)) {
    if (why) *why = "uncertainty." + sub;
    return false;
  }
  return true;
}

ConstantVelocityPredictor::ConstantVelocityPredictor(ConstantVelocityOptions options)
    : options_(std::move(options)) {
  std::string why;
  if (!options_.IsValid(&why)) throw ConfigError("constant-velocity options", why);
}

JointForecast ConstantVelocityPredictor::Predict(const PredictionRequest& request) {
  detail::CheckRequest(request);
  const Scenario& s = *request.scenario;
  JointForecast out;
  out.dt_s = s.dt_s;
  out.origin_step = request.current_step;
  out.mode_probabilities = {1.0};
  for (const Track* track : detail::RequestedTracks(request)) {
    const detail::StartState start = detail::EstimateStart(*track, request.current_step, s.dt_s);
    const double heading = detail::MotionHeading(start, options_.min_speed_for_heading_mps);
    AgentForecastTrack f = ForecastTrackFor(*track);
    std::vector<ForecastState> mode(request.horizon_steps);
    for (int t = 0; t < request.horizon_steps; ++t) {
      const double tau = start.gap_s + (t + 1) * s.dt_s;
      const Vec2 p = start.position + tau * start.velocity;
      mode[t].x = p.x;
      mode[t].y = p.y;
      mode[t].heading = heading;
      detail::SetCovariance(tau, heading, options_.uncertainty, &mode[t]);
    }
    f.modes.push_back(std::move(mode));
    out.agents.push_back(std::move(f));
  }
  return out;
}

}  // namespace cogdrive::predict
