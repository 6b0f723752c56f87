#include <algorithm>
#include <cmath>
#include <numeric>

#include "baseline_util.h"
#include "cogdrive/core/error.h"
#include "cogdrive/map/lane_graph.h"
#include "cogdrive/map/polyline.h"
#include "cogdrive/predict/baselines.h"

namespace cogdrive::predict {

namespace {

struct Candidate {
  std::vector<ForecastState> states;
  double log_weight = 0.0;
  double weight = 0.0;  // exp(log_weight - max), merged by deduplication
};

// Position and heading at arc length s along `line`, continuing straight past its end.
void AlongLine(const Polyline& line, double length, double s, Vec2* p, double* heading) {
  if (s <= length) {
    *p = Interpolate(line, s);
    *heading = HeadingAt(line, s);
    return;
  }
  *heading = HeadingAt(line, length);
  *p = line.back() + (s - length) * Vec2{std::cos(*heading), std::sin(*heading)};
}

bool Duplicates(const Candidate& a, const Candidate& b, double d) {
  const size_t n = a.states.size();
  for (size_t t : {n / 2, n - 1}) {
    const ForecastState &sa = a.states[t], &sb = b.states[t];
    if (std::hypot(sa.x - sb.x, sa.y - sb.y) >= d) return false;
  }
  return true;
}


// One candidate that stays at the start position and heading (a stationary object type).
Candidate StationaryCandidate(const detail::StartState& start, int horizon, double dt,
                              const LaneFollowingOptions& o) {
  Candidate c;
  c.states.resize(horizon);
  for (int t = 0; t < horizon; ++t) {
    c.states[t].x = start.position.x;
    c.states[t].y = start.position.y;
    c.states[t].heading = start.heading;
    detail::SetCovariance(start.gap_s + (t + 1) * dt, start.heading, o.constant_velocity.uncertainty,
                          &c.states[t]);
  }
  return c;
}

// Lane candidates: routes from the nearest vehicle/bus lanes x speed profiles, weighted by
// the lane match (lateral offset, heading error), the route's branching and the profile's
// prior; the lateral offset decays along the route.
void AddLaneCandidates(const LaneGraph& graph, const Map& map, const detail::StartState& start, int horizon,
                       double dt, double profile_prior_sum, const LaneFollowingOptions& o,
                       std::vector<Candidate>* candidates) {
  const double max_tau = start.gap_s + horizon * dt;
  double needed = 0.0;
  for (const auto& p : o.speed_profiles)
    needed = std::max(needed, detail::Travelled(start.speed, p.accel_mps2, o.max_speed_mps, max_tau));
  int used = 0;
  for (const LaneMatch& m : graph.NearestLanes(start.position, o.lane_search_radius_m, start.heading)) {
    if (used >= o.max_start_lanes) break;
    const LaneType type = map.lane_segments[m.lane_index].lane_type;
    if (type != LaneType::kVehicle && type != LaneType::kBus) continue;
    if (std::abs(m.heading_error) > o.max_heading_error_rad) continue;
    ++used;
    const double match_log_w = -0.5 * std::pow(m.lateral / o.lateral_sigma_m, 2) -
                               0.5 * std::pow(m.heading_error / o.heading_sigma_rad, 2);
    for (const auto& route : graph.AllRoutes(m.lane_id, needed + 5.0, o.max_routes_per_lane, m.s)) {
      double route_prior = 1.0;
      for (size_t i = 0; i + 1 < route.size(); ++i)
        route_prior /= std::max<size_t>(1, graph.Successors(route[i]).size());
      const Polyline line = graph.RouteCenterline(route);
      if (line.size() < 2) continue;
      const double length = Length(line);
      for (const auto& profile : o.speed_profiles) {
        Candidate c;
        c.log_weight = match_log_w + std::log(route_prior) + std::log(profile.prior / profile_prior_sum);
        c.states.resize(horizon);
        for (int t = 0; t < horizon; ++t) {
          const double tau = start.gap_s + (t + 1) * dt;
          Vec2 p;
          double h = 0.0;
          AlongLine(line, length, m.s + detail::Travelled(start.speed, profile.accel_mps2, o.max_speed_mps, tau),
                    &p, &h);
          const double lat = m.lateral * std::exp(-tau / o.lateral_decay_s);
          p = p + lat * Vec2{-std::sin(h), std::cos(h)};
          c.states[t].x = p.x;
          c.states[t].y = p.y;
          c.states[t].heading = h;
          detail::SetCovariance(tau, h, o.constant_velocity.uncertainty, &c.states[t]);
        }
        candidates->push_back(std::move(c));
      }
    }
  }
}

// Fallback without a lane: constant velocity with speed profiles x constant-curvature turns
// (straight, left, right).
void AddFallbackCandidates(const detail::StartState& start, int horizon, double dt, double profile_prior_sum,
                           const LaneFollowingOptions& o, std::vector<Candidate>* candidates) {
  const double dir0 = start.speed > 1e-9 ? std::atan2(start.velocity.y, start.velocity.x) : start.heading;
  const double heading0 = detail::MotionHeading(start, o.constant_velocity.min_speed_for_heading_mps);
  // Curvature (1/m) that turns at the yaw rate at the current speed (>= 1 m/s assumed so
  // a nearly stopped agent does not spin).
  const double kappa = o.fallback_yaw_rate_rps / std::max(start.speed, 1.0);
  const double side_prior = 0.5 * (1.0 - o.fallback_straight_prior);
  for (int turn : {0, 1, -1}) {
    const double turn_prior = turn == 0 ? o.fallback_straight_prior : side_prior;
    if (turn != 0 && (kappa == 0 || side_prior <= 0)) continue;
    for (const auto& profile : o.speed_profiles) {
      Candidate c;
      c.log_weight = std::log(turn_prior) + std::log(profile.prior / profile_prior_sum);
      c.states.resize(horizon);
      const double k = turn * kappa;
      for (int t = 0; t < horizon; ++t) {
        const double tau = start.gap_s + (t + 1) * dt;
        const double s = profile.accel_mps2 == 0 && turn == 0
                             ? start.speed * tau  // exactly the constant-velocity mode
                             : detail::Travelled(start.speed, profile.accel_mps2, o.max_speed_mps, tau);
        Vec2 p = start.position;
        if (k == 0) {
          p = p + s * Vec2{std::cos(dir0), std::sin(dir0)};
        } else {
          p = p + (1.0 / k) * Vec2{std::sin(dir0 + k * s) - std::sin(dir0), std::cos(dir0) - std::cos(dir0 + k * s)};
        }
        c.states[t].x = p.x;
        c.states[t].y = p.y;
        c.states[t].heading = WrapAngle(heading0 + k * s);
        detail::SetCovariance(tau, c.states[t].heading, o.constant_velocity.uncertainty, &c.states[t]);
      }
      candidates->push_back(std::move(c));
    }
  }
}

// Weights, deduplication (the more probable absorbs the other), the K best: the track's
// modes (padded to num_modes with the best candidate at p = 0) and their probabilities.
AgentForecastTrack KeepBestModes(std::vector<Candidate> candidates, const Track& track,
                                 const LaneFollowingOptions& o, std::vector<double>* probabilities) {
  double max_log = -INFINITY;
  for (const auto& c : candidates) max_log = std::max(max_log, c.log_weight);
  for (auto& c : candidates) c.weight = std::exp(c.log_weight - max_log);
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const Candidate& a, const Candidate& b) { return a.weight > b.weight; });
  std::vector<Candidate> kept;
  for (auto& c : candidates) {
    auto dup = std::find_if(kept.begin(), kept.end(),
                            [&](const Candidate& k) { return Duplicates(k, c, o.dedup_distance_m); });
    if (dup != kept.end()) {
      dup->weight += c.weight;
    } else {
      kept.push_back(std::move(c));
    }
  }
  std::stable_sort(kept.begin(), kept.end(),
                   [](const Candidate& a, const Candidate& b) { return a.weight > b.weight; });
  if (static_cast<int>(kept.size()) > o.num_modes) kept.resize(o.num_modes);
  double total = 0.0;
  for (const auto& c : kept) total += c.weight;

  AgentForecastTrack f = ForecastTrackFor(track);
  probabilities->clear();
  for (const auto& c : kept) {
    f.modes.push_back(c.states);
    probabilities->push_back(c.weight / total);
  }
  while (static_cast<int>(f.modes.size()) < o.num_modes) {  // pad: best candidate, p = 0
    f.modes.push_back(f.modes.front());
    probabilities->push_back(0.0);
  }
  return f;
}

}  // namespace

bool LaneFollowingOptions::IsValid(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  if (num_modes < 1) return fail("num_modes: must be >= 1");
  if (!(std::isfinite(lane_search_radius_m) && lane_search_radius_m >= 0))
    return fail("lane_search_radius_m: must be finite and >= 0");
  if (!(max_heading_error_rad >= 0 && max_heading_error_rad <= kPi))
    return fail("max_heading_error_rad: must be in [0, pi]");
  if (max_start_lanes < 0) return fail("max_start_lanes: must be >= 0");
  if (max_routes_per_lane < 1) return fail("max_routes_per_lane: must be >= 1");
  if (!positive(lateral_sigma_m)) return fail("lateral_sigma_m: must be > 0");
  if (!positive(heading_sigma_rad)) return fail("heading_sigma_rad: must be > 0");
  if (!positive(lateral_decay_s)) return fail("lateral_decay_s: must be > 0");
  if (!positive(max_speed_mps)) return fail("max_speed_mps: must be > 0");
  if (speed_profiles.empty()) return fail("speed_profiles: must not be empty");
  for (size_t i = 0; i < speed_profiles.size(); ++i) {
    if (!std::isfinite(speed_profiles[i].accel_mps2))
      return fail("speed_profiles[" + std::to_string(i) + "].accel_mps2: must be finite");
    if (!positive(speed_profiles[i].prior))
      return fail("speed_profiles[" + std::to_string(i) + "].prior: must be > 0");
  }
  if (!(std::isfinite(fallback_yaw_rate_rps) && fallback_yaw_rate_rps >= 0))
    return fail("fallback_yaw_rate_rps: must be finite and >= 0");
  if (!(fallback_straight_prior > 0 && fallback_straight_prior <= 1))
    return fail("fallback_straight_prior: must be in (0, 1]");
  if (!(std::isfinite(dedup_distance_m) && dedup_distance_m >= 0))
    return fail("dedup_distance_m: must be finite and >= 0");
  std::string sub;
  if (!constant_velocity.IsValid(&sub)) return fail("constant_velocity." + sub);
  return true;
}

LaneFollowingPredictor::LaneFollowingPredictor(LaneFollowingOptions options)
    : options_(std::move(options)) {
  std::string why;
  if (!options_.IsValid(&why)) throw ConfigError("lane-following options", why);
}

LaneFollowingPredictor::~LaneFollowingPredictor() = default;

const LaneGraph& LaneFollowingPredictor::GraphFor(const std::shared_ptr<const Map>& map) {
  if (!graph_ || graph_map_ != map) {
    graph_ = std::make_unique<LaneGraph>(map);
    graph_map_ = map;
  }
  return *graph_;
}

JointForecast LaneFollowingPredictor::Predict(const PredictionRequest& request) {
  detail::CheckRequest(request);
  const Scenario& scene = *request.scenario;
  const LaneFollowingOptions& o = options_;
  const int horizon = request.horizon_steps;
  const double dt = scene.dt_s;
  double profile_prior_sum = 0.0;
  for (const auto& p : o.speed_profiles) profile_prior_sum += p.prior;

  JointForecast out;
  out.dt_s = dt;
  out.origin_step = request.current_step;
  std::vector<std::vector<double>> agent_probabilities;
  int owner = 0;  // whose probabilities are the joint ones

  for (const Track* track : detail::RequestedTracks(request)) {
    const detail::StartState start = detail::EstimateStart(*track, request.current_step, dt);
    std::vector<Candidate> candidates;
    // Objects that do not move by their Argoverse 2 type (static, background, construction)
    // stay where they are: one candidate, so no speed profile pushes a parked object along.
    const bool stationary = IsStationaryType(track->type);
    if (stationary) candidates.push_back(StationaryCandidate(start, horizon, dt, o));
    if (!stationary && IsVehicleLike(track->type) && scene.map && !scene.map->Empty())
      AddLaneCandidates(GraphFor(scene.map), *scene.map, start, horizon, dt, profile_prior_sum, o, &candidates);
    if (candidates.empty()) AddFallbackCandidates(start, horizon, dt, profile_prior_sum, o, &candidates);

    std::vector<double> probabilities;
    AgentForecastTrack f = KeepBestModes(std::move(candidates), *track, o, &probabilities);
    if (track->id == scene.focal_track_id) owner = static_cast<int>(out.agents.size());
    out.agents.push_back(std::move(f));
    agent_probabilities.push_back(std::move(probabilities));
  }
  out.mode_probabilities = agent_probabilities.empty()
                               ? std::vector<double>(o.num_modes, 1.0 / o.num_modes)
                               : agent_probabilities[owner];
  return out;
}

}  // namespace cogdrive::predict
