// cogdrive/predict/baselines.h — the built-in, map-aware but learning-free forecasters. They
// implement the same Predictor interface as the learned model, so evaluation, planning and
// simulation can run (and be compared) without LibTorch.
//
// Frame and units: the scenario's map frame, metres, seconds, radians (see core/forecast.h).
// Forecast step t is at time tau = (t + 1) * dt after the request's current step.
//
// Both baselines predict every agent independently from its last valid state at or before
// the current step (a track last seen g steps earlier is extrapolated from there, its time
// offset g * dt added to tau).
//
// Velocity estimate (both): the state's (vx, vy) when finite, else the difference of the last
// two valid positions over their time gap, else zero.
//
// Uncertainty model (both): each predicted position carries a Gaussian whose standard
// deviations along and across the predicted direction of travel grow with the elapsed time
// tau (s):  sigma_long = sigma0 + long_growth * tau^2,  sigma_lat = sigma0 + lat_growth * tau^2,
// rotated into the map frame by the predicted heading. Defaults (0.3 m, 0.1 m/s^2,
// 0.05 m/s^2) give 0.3 m at tau = 0, 1.9 m / 1.1 m at 4 s and 3.9 m / 2.1 m at 6 s: roughly
// the spread of constant-velocity errors on Argoverse 2 (an unmodelled acceleration a gives
// a/2 * tau^2).
//
// Example:
//   LaneFollowingPredictor lf;                       // K = 6
//   PredictionRequest req{&scene, scene.num_observed - 1, {scene.focal_track_id}, 60};
//   JointForecast f = lf.Predict(req);               // f.NumModes() == 6
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "cogdrive/core/forecast.h"
#include "cogdrive/predict/predictor.h"

namespace cogdrive {
class LaneGraph;
struct Map;
}  // namespace cogdrive

namespace cogdrive::predict {

struct UncertaintyOptions {
  double sigma0_m = 0.3;                    // position std. dev. at tau = 0, m
  double long_growth_m_per_s2 = 0.1;        // along-track growth, m / s^2 (times tau^2)
  double lat_growth_m_per_s2 = 0.05;        // cross-track growth, m / s^2 (times tau^2)
  bool IsValid(std::string* why) const;
};

struct ConstantVelocityOptions {
  // Below this speed (m/s) the predicted heading is the last observed heading, not the
  // direction of a velocity that is mostly noise.
  double min_speed_for_heading_mps = 0.5;
  UncertaintyOptions uncertainty;
  bool IsValid(std::string* why) const;
};

// "constant-velocity": K = 1. The last velocity held, positions integrated from the last
// observed position; heading = velocity direction (last heading when slow).
class ConstantVelocityPredictor : public Predictor {
 public:
  explicit ConstantVelocityPredictor(ConstantVelocityOptions options = {});  // throws ConfigError
  std::string Name() const override { return "constant-velocity"; }
  JointForecast Predict(const PredictionRequest& request) override;

 private:
  ConstantVelocityOptions options_;
};

// A speed profile: constant acceleration from the current speed, speed clamped to
// [0, max_speed_mps] (a decelerating agent stops and stays).
struct SpeedProfile {
  std::string name;
  double accel_mps2 = 0.0;
  double prior = 1.0;  // relative prior weight (> 0)
};

struct LaneFollowingOptions {
  int num_modes = 6;  // K
  // Lanes considered for an agent: those within this distance (m) of its position ...
  double lane_search_radius_m = 3.0;
  // ... whose direction differs from the agent's heading by at most this (rad, ~57 deg) ...
  double max_heading_error_rad = 1.0;
  // ... the best few (LaneGraph::NearestLanes ranking with heading).
  int max_start_lanes = 3;
  int max_routes_per_lane = 8;  // LaneGraph::AllRoutes limit
  // Candidate score (log-weight; probabilities are the normalised exp of it):
  //   -0.5 (lateral / lateral_sigma_m)^2 - 0.5 (heading_error / heading_sigma_rad)^2
  //   + log(route prior) + log(profile prior),
  // route prior = product over the forks it passes of 1 / (number of successors), so the
  // routes from one lane share its weight equally at each fork.
  double lateral_sigma_m = 1.0;
  double heading_sigma_rad = 0.5;
  // Lateral offset from the centreline decays as exp(-tau / lateral_decay_s): agents settle
  // onto the lane centre.
  double lateral_decay_s = 2.0;
  double max_speed_mps = 35.0;  // speed cap of the accelerating profile
  std::vector<SpeedProfile> speed_profiles{
      {"constant", 0.0, 0.5}, {"accelerate", 1.0, 0.25}, {"decelerate", -1.5, 0.25}};
  // Fallback for agents with no lane (non-vehicles, off-map, no matching lane): constant
  // velocity with the same speed profiles times a constant yaw rate (rad/s) of 0, +r, -r
  // with priors straight_prior, (1 - straight_prior) / 2 each.
  double fallback_yaw_rate_rps = 0.15;
  double fallback_straight_prior = 0.5;
  // Two candidates whose positions differ by less than this (m) at the middle and the final
  // step are duplicates; the more probable one keeps both weights.
  double dedup_distance_m = 1.0;
  // Vehicle-like agents (IsVehicleLike) follow lanes of type VEHICLE and BUS; others fall back.
  ConstantVelocityOptions constant_velocity;  // velocity/heading estimate, uncertainty
  bool IsValid(std::string* why) const;
};

// "lane-following": multimodal, K = num_modes. Candidates = (routes from the agent's nearest
// lanes) x (speed profiles); the agent moves along each route's centreline by the profile's
// arc length (straight on past a route's end). Deduplicated, the K best kept, probabilities
// normalised over them. An agent with fewer than K distinct candidates repeats its most
// probable one with probability 0.
//
// Joint modes: agents are predicted independently; joint mode k = every agent's k-th most
// probable candidate (by rank), and the joint probability of mode k = the focal agent's
// probability of its k-th candidate (or the first requested agent's when the focal is not
// among them). This is a baseline convention, not a joint model.
class LaneFollowingPredictor : public Predictor {
 public:
  explicit LaneFollowingPredictor(LaneFollowingOptions options = {});  // throws ConfigError
  ~LaneFollowingPredictor() override;
  std::string Name() const override { return "lane-following"; }
  JointForecast Predict(const PredictionRequest& request) override;

 private:
  const LaneGraph& GraphFor(const std::shared_ptr<const Map>& map);

  LaneFollowingOptions options_;
  std::shared_ptr<const Map> graph_map_;  // the map graph_ was built for (kept alive)
  std::unique_ptr<LaneGraph> graph_;
};

}  // namespace cogdrive::predict
