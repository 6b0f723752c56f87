#include "cogdrive/sim/metrics.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <sstream>

#include <Eigen/Dense>
#include <nlohmann/json.hpp>

#include "cogdrive/core/error.h"
#include "cogdrive/map/drivable_surface.h"
#include "cogdrive/map/map.h"
#include "cogdrive/map/polyline.h"

namespace cogdrive::sim {

namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();

// Fraction u in [0, 1] of the point of segment [a, b] closest to p.
double ClosestFraction(Vec2 p, Vec2 a, Vec2 b) {
  const Vec2 ab = b - a;
  const double len2 = Dot(ab, ab);
  return len2 > 0 ? std::clamp(Dot(p - a, ab) / len2, 0.0, 1.0) : 0.0;
}


// Arc length gained along `route` by the samples, tracked locally (each projection searched
// from the previous one, within [s - 5 m, s + 50 m]), so a route that loops or passes near
// itself (a roundabout) is not short-cut to a later lap.
double RouteProgress(const Polyline& route, const std::vector<EgoSample>& samples) {
  if (route.size() < 2 || samples.empty()) return 0.0;
  const std::vector<double> cum = CumulativeLength(route);
  auto project = [&](Vec2 p, double s_lo, double s_hi) {
    double best_d = kInfinity, best_s = 0;
    for (size_t i = 0; i + 1 < route.size(); ++i) {
      if (cum[i + 1] < s_lo || cum[i] > s_hi) continue;
      const double u = ClosestFraction(p, route[i], route[i + 1]);
      const double d = Distance(p, route[i] + u * (route[i + 1] - route[i]));
      if (d < best_d) best_d = d, best_s = cum[i] + u * (cum[i + 1] - cum[i]);
    }
    return best_s;
  };
  const double s0 = Project(route, {samples.front().x, samples.front().y}).s;
  double s = s0;
  for (size_t k = 1; k < samples.size(); ++k) s = project({samples[k].x, samples[k].y}, s - 5.0, s + 50.0);
  return s - s0;
}

double PathLength(const std::vector<Vec2>& points) {
  double s = 0;
  for (size_t i = 1; i < points.size(); ++i) s += Distance(points[i - 1], points[i]);
  return s;
}

nlohmann::ordered_json Num(double x) {
  return std::isfinite(x) ? nlohmann::ordered_json(x) : nlohmann::ordered_json(nullptr);
}

nlohmann::ordered_json PercentilesJson(const Percentiles& p) {
  return {{"p50", Num(p.p50)}, {"p90", Num(p.p90)}, {"p99", Num(p.p99)}, {"max", Num(p.max)}, {"mean", Num(p.mean)}};
}

}  // namespace

std::vector<double> SavitzkyGolay(const std::vector<double>& v, int window, int order, int deriv, double dt) {
  const int n = static_cast<int>(v.size());
  std::vector<double> out(n, 0.0);
  if (n == 0) return out;
  const int w = std::min(window, n);
  const int p = std::min(order, w - 1);
  if (deriv > p) return out;
  double fact = 1.0;
  for (int i = 2; i <= deriv; ++i) fact *= i;
  const double scale = fact / std::pow(dt, deriv);
  const int half = w / 2;
  const bool even = w % 2 == 0;
  Eigen::MatrixXd V(w, p + 1);
  Eigen::VectorXd y(w);
  for (int k = 0; k < n; ++k) {
    // scipy: the first and last `half` samples read the polynomial fitted to the first or
    // last w samples at their own positions; the others the window's polynomial at its
    // centre, which for an even w is half a sample after k (window [k - half + 1, k + half]).
    const bool interior = k >= half && k < n - half;
    const int lo = interior ? k - half + (even ? 1 : 0) : (k < half ? 0 : n - w);
    const double at = interior && even ? k + 0.5 : k;
    // Least squares v ~ sum_e c_e x^e, x = j - at (samples); d^deriv/dx^deriv at 0 is deriv! c_deriv.
    for (int r = 0; r < w; ++r) {
      const double x = lo + r - at;
      double pw = 1.0;
      for (int e = 0; e <= p; ++e, pw *= x) V(r, e) = pw;
      y(r) = v[lo + r];
    }
    out[k] = scale * V.colPivHouseholderQr().solve(y)(deriv);
  }
  return out;
}


OrientedBox EgoBox(const EgoSample& e, const planner::EgoGeometry& g) {
  return {{e.x, e.y}, e.heading, g.length_m, g.width_m};
}

OrientedBox AgentBox(const Track& t, const AgentState& s) {
  const BoxSize size = AgentBoxSize(t);
  return {s.position(), s.heading, size.length_m, size.width_m};
}

Percentiles ComputePercentiles(std::vector<double> v) {
  Percentiles p;
  if (v.empty()) return p;
  std::sort(v.begin(), v.end());
  auto at = [&](double q) {  // linear interpolation between order statistics
    const double r = q * (v.size() - 1);
    const size_t i = static_cast<size_t>(std::floor(r));
    const size_t j = std::min(i + 1, v.size() - 1);
    return v[i] + (r - i) * (v[j] - v[i]);
  };
  p.p50 = at(0.5);
  p.p90 = at(0.9);
  p.p99 = at(0.99);
  p.max = v.back();
  double s = 0;
  for (double x : v) s += x;
  p.mean = s / v.size();
  return p;
}

int RunMetrics::agent_fault_collisions() const {
  return static_cast<int>(std::count_if(collisions.begin(), collisions.end(),
                                        [](const CollisionEvent& c) { return c.agent_fault; }));
}

bool RunMetrics::at_fault_collision() const {
  return std::any_of(collisions.begin(), collisions.end(), [](const CollisionEvent& c) { return c.at_fault; });
}

namespace {

// The run's scene, variant, agents and timing.
void SetRunIdentity(const SimRun& run, RunMetrics* out) {
  RunMetrics& m = *out;
  m.scenario_id = run.scenario_id;
  auto layout = run.scene.tags.find("layout");
  m.layout = layout != run.scene.tags.end() ? layout->second : run.scene.source;
  auto rare = run.scene.tags.find("rare");
  m.rare = rare != run.scene.tags.end() ? rare->second : (run.scene.source == "generated" ? "none" : "");
  m.ego_id = run.ego_id;
  m.predictor = run.predictor;
  m.variant = run.variant;
  m.agents = run.agents.policy;
  m.reactive_agents = run.agents.reactive + run.agents.waiting_pedestrians;
  m.replay_agents = run.agents.replay;
  m.replayed_ids = run.agents.replayed_ids;
  m.replayed_steps = run.agents.replayed_steps;
  m.sumo_start_error_m = run.agents.sumo_start_error_m;
  m.num_cycles = static_cast<int>(run.cycles.size());
  m.duration_s = (run.ego.size() - 1) * run.dt_s;
  m.target_speed_mps = run.target_speed_mps;
  m.target_speed_source = run.target_speed_source;
}

// Whether a corner of the box lies off the drivable surface (beyond the tolerance).
bool OffDrivable(const DrivableSurface& surface, const OrientedBox& box, double tolerance) {
  const std::array<Vec2, 4> corners = box.Corners();
  return std::any_of(corners.begin(), corners.end(), [&](Vec2 c) { return !surface.Contains(c, tolerance); });
}

// Whether the logged ego's box (run geometry, logged pose) overlaps replayed agent `t`'s
// logged box at a step within `window` steps of `step`.
bool LoggedEgoOverlaps(const SimRun& run, const Track& t, int step, int window) {
  const auto& ego = run.logged_ego.states;
  for (int k = std::max(0, step - window); k <= step + window; ++k) {
    if (k >= static_cast<int>(ego.size()) || k >= static_cast<int>(t.states.size())) break;
    if (!ego[k].valid || !t.states[k].valid) continue;
    const OrientedBox logged{ego[k].position(), ego[k].heading, run.geometry.length_m, run.geometry.width_m};
    if (BoxesOverlap(logged, AgentBox(t, t.states[k]))) return true;
  }
  return false;
}

// A collision of the ego sample `e` with agent `t` in state `s`: its kind by where the agent
// touches the ego (ego frame) and who moves, and who is at fault.
CollisionEvent ClassifyCollision(const SimRun& run, const EgoSample& e, const Track& t, const AgentState& s,
                                 double agent_speed, const DrivableSurface& surface, const MetricsOptions& o) {
  CollisionEvent c;
  c.step = e.step;
  c.t_s = e.t_s;
  c.agent_id = t.id;
  c.agent_type = ToString(t.type);
  c.ego_speed_mps = e.v;
  const Vec2 local = Pose2{{e.x, e.y}, e.heading}.ToLocal(s.position());
  if (e.v < o.stopped_speed_mps) {
    c.kind = "stopped_ego";
  } else if (local.x < -0.25 * run.geometry.length_m && agent_speed >= o.stationary_speed_mps) {
    c.kind = "rear";
  } else if (agent_speed < o.stationary_speed_mps) {
    c.kind = "stationary_agent";
  } else if (local.x > 0.25 * run.geometry.length_m) {
    c.kind = "front";
  } else {
    c.kind = "lateral";
  }
  // nuPlan's rule: a lateral contact is the ego's fault only when it straddles lanes or is
  // off the drivable surface (changing lanes, cutting a corner), not in its own lane.
  if (c.kind == "lateral" && !surface.empty()) {
    const OrientedBox box = EgoBox(e, run.geometry);
    const std::array<Vec2, 4> corners = box.Corners();
    c.ego_out_of_lane = OffDrivable(surface, box, o.off_drivable_tolerance_m) ||
                        !surface.WithinOneLane({corners.begin(), corners.end()}, o.off_drivable_tolerance_m);
  }
  const bool reactive = run.agents.reactive_ids.count(t.id) > 0;
  // Only a standing box: a logged ego may well collide with a moving agent (a constructed or
  // generated log can hold a crash), but a recorded driver does not drive through a parked car.
  c.log_overlap = !reactive && agent_speed < o.stationary_speed_mps &&
                  LoggedEgoOverlaps(run, t, e.step, static_cast<int>(std::lround(1.0 / run.dt_s)));
  c.at_fault = !c.log_overlap && c.kind != "stopped_ego" && c.kind != "rear" && (c.kind != "lateral" || c.ego_out_of_lane);
  c.agent_fault = !c.at_fault && !c.log_overlap && reactive;
  return c;
}

// Time (s) until the ego box and the agent box overlap when both keep their velocities,
// searched in steps of o.ttc_step_s up to o.ttc_horizon_s and below `below`; kInfinity when
// they do not.
double TimeToCollision(const OrientedBox& ego, double ego_speed, Vec2 fwd, const OrientedBox& box,
                       const AgentState& s, double below, const MetricsOptions& o) {
  for (double tau = o.ttc_step_s; tau <= o.ttc_horizon_s + 1e-9 && tau < below; tau += o.ttc_step_s) {
    OrientedBox ea = ego, aa = box;
    ea.center = ego.center + (ego_speed * tau) * fwd;
    aa.center = box.center + tau * Vec2{s.vx, s.vy};
    if (BoxesOverlap(ea, aa)) return tau;
  }
  return kInfinity;
}

// Per ego sample: distances, collisions, time to collision, off the drivable surface, speed.
void AddSampleMetrics(const SimRun& run, const MetricsOptions& o, RunMetrics* out) {
  RunMetrics& m = *out;
  const double dt = run.dt_s;
  const DrivableSurface surface(run.scene.map.get());
  std::map<std::string, bool> hit;
  double speed_sum = 0;
  for (const EgoSample& e : run.ego) {
    const OrientedBox ego = EgoBox(e, run.geometry);
    const Vec2 fwd{std::cos(e.heading), std::sin(e.heading)};
    double step_ttc = kInfinity;
    for (const Track& t : run.scene.tracks) {
      if (t.id == run.ego_id || e.step >= static_cast<int>(t.states.size())) continue;
      const AgentState& s = t.states[e.step];
      if (!s.valid) continue;
      const OrientedBox box = AgentBox(t, s);
      const double gap = BoxDistance(ego, box);
      if (gap < m.min_distance_m) m.min_distance_m = gap, m.closest_agent = t.id;
      const double agent_speed = std::hypot(s.vx, s.vy);
      if (gap <= 0.0) {
        if (hit[t.id]) continue;
        hit[t.id] = true;
        if (e.step == run.start_step) {  // already touching in the log when control starts
          m.initial_overlaps.push_back(t.id);
          continue;
        }
        if (e.step == 0 || !t.states[e.step - 1].valid) {  // the track begins inside the ego's box
          m.appeared_overlaps.push_back(t.id);
          continue;
        }
        m.collisions.push_back(ClassifyCollision(run, e, t, s, agent_speed, surface, o));
        continue;
      }
      // Time to collision under constant velocities.
      if (e.v < o.stopped_speed_mps) continue;
      const double reach = (e.v + agent_speed) * o.ttc_horizon_s + 0.5 * (run.geometry.length_m + box.length_m) + 1.0;
      if (Distance(ego.center, box.center) > reach) continue;
      const double ttc = TimeToCollision(ego, e.v, fwd, box, s, step_ttc, o);
      if (ttc < kInfinity) step_ttc = ttc;
    }
    m.min_ttc_s = std::min(m.min_ttc_s, step_ttc);
    if (step_ttc < o.ttc_threshold_s) m.ttc_below_threshold_s += dt;
    if (!surface.empty() && OffDrivable(surface, ego, o.off_drivable_tolerance_m)) m.off_drivable_s += dt;
    speed_sum += e.v;
    m.max_speed_mps = std::max(m.max_speed_mps, e.v);
  }
  m.mean_speed_mps = speed_sum / run.ego.size();
}

// Progress along the route and against the logged ego's distance over the same time.
void AddProgressMetrics(const SimRun& run, RunMetrics* out) {
  RunMetrics& m = *out;
  m.progress_m = RouteProgress(run.corridor.centerline, run.ego);
  std::vector<Vec2> path, logged;
  for (const EgoSample& e : run.ego) path.push_back({e.x, e.y});
  bool logged_ok = true;
  for (int k = run.start_step; k <= run.end_step; ++k) {
    if (k >= static_cast<int>(run.logged_ego.states.size()) || !run.logged_ego.states[k].valid) {
      logged_ok = false;
      break;
    }
    logged.push_back(run.logged_ego.states[k].position());
  }
  if (logged_ok) {
    m.logged_progress_m = PathLength(logged);
    if (m.logged_progress_m > 0.5) m.progress_ratio = PathLength(path) / m.logged_progress_m;
  }
}

// The comfort signals of a run's ego samples, as nuPlan's metrics extract them
// (nuplan-devkit nuplan/planning/metrics/utils/state_extractors.py): the longitudinal and
// lateral acceleration and its magnitude from the ego's state, smoothed (Savitzky-Golay,
// order 2, window 8); jerk the derivative of the smoothed acceleration (order 2, window
// 15); yaw rate and yaw acceleration derivatives of the unwrapped heading (window 5: nuPlan
// does not pass its window argument on; order 2, and order 3 for the second derivative).
// The state's acceleration is the plant's (tangential a, and v * yaw_rate across, at the
// box centre; the rear-axle offset terms are left out).
struct ComfortSignals {
  std::vector<double> lon, yaw_rate, lat, lon_jerk, jerk, yaw_accel;
};
// From the state's longitudinal and lateral acceleration (m/s^2) and its heading (rad, in
// any branch: unwrapped here), one value per sample dt apart.
ComfortSignals ComfortSignalsOf(const std::vector<double>& acc, const std::vector<double>& lat,
                                const std::vector<double>& heading_any, double dt) {
  std::vector<double> mag, heading;
  for (size_t k = 0; k < acc.size(); ++k) {
    mag.push_back(std::hypot(acc[k], lat[k]));
    heading.push_back(k == 0 ? heading_any[0] : heading.back() + WrapAngle(heading_any[k] - heading_any[k - 1]));
  }
  ComfortSignals c;
  c.lon = SavitzkyGolay(acc, 8, 2, 0, dt);
  c.lat = SavitzkyGolay(lat, 8, 2, 0, dt);
  c.lon_jerk = SavitzkyGolay(c.lon, 15, 2, 1, dt);
  c.jerk = SavitzkyGolay(SavitzkyGolay(mag, 8, 2, 0, dt), 15, 2, 1, dt);
  c.yaw_rate = SavitzkyGolay(heading, 5, 2, 1, dt);
  c.yaw_accel = SavitzkyGolay(heading, 5, 3, 2, dt);
  return c;
}
ComfortSignals ComputeComfortSignals(const SimRun& run) {
  std::vector<double> acc, lat, heading;
  for (const EgoSample& e : run.ego) {
    acc.push_back(e.acceleration);
    lat.push_back(e.v * e.yaw_rate);
    heading.push_back(e.heading);
  }
  return ComfortSignalsOf(acc, lat, heading, run.dt_s);
}

// The extremes of ComfortSignals and the thresholds they break.
struct ComfortReading {
  double min_lon_accel = 0, max_lon_accel = 0, max_abs_lat_accel = 0, max_abs_yaw_rate = 0;
  double max_abs_yaw_accel = 0, max_abs_lon_jerk = 0, max_abs_jerk = 0;
  std::vector<std::string> violations;  // e.g. "max_abs_lon_jerk 5.20 > 4.13"
};
ComfortReading ReadComfort(const ComfortSignals& s, const ComfortThresholds& c) {
  ComfortReading r;
  for (size_t k = 0; k < s.lon.size(); ++k) {
    r.min_lon_accel = std::min(r.min_lon_accel, s.lon[k]);
    r.max_lon_accel = std::max(r.max_lon_accel, s.lon[k]);
    r.max_abs_lat_accel = std::max(r.max_abs_lat_accel, std::abs(s.lat[k]));
    r.max_abs_yaw_rate = std::max(r.max_abs_yaw_rate, std::abs(s.yaw_rate[k]));
    r.max_abs_yaw_accel = std::max(r.max_abs_yaw_accel, std::abs(s.yaw_accel[k]));
    r.max_abs_lon_jerk = std::max(r.max_abs_lon_jerk, std::abs(s.lon_jerk[k]));
    r.max_abs_jerk = std::max(r.max_abs_jerk, std::abs(s.jerk[k]));
  }
  auto check = [&](const char* name, double value, double limit, bool below) {
    if (below ? value < limit : value > limit) {
      char buf[120];
      std::snprintf(buf, sizeof(buf), "%s %.2f %s %.2f", name, value, below ? "<" : ">", limit);
      r.violations.push_back(buf);
    }
  };
  check("min_lon_accel", r.min_lon_accel, c.min_lon_accel, true);
  check("max_lon_accel", r.max_lon_accel, c.max_lon_accel, false);
  check("max_abs_lat_accel", r.max_abs_lat_accel, c.max_abs_lat_accel, false);
  check("max_abs_yaw_rate", r.max_abs_yaw_rate, c.max_abs_yaw_rate, false);
  check("max_abs_yaw_accel", r.max_abs_yaw_accel, c.max_abs_yaw_accel, false);
  check("max_abs_lon_jerk", r.max_abs_lon_jerk, c.max_abs_lon_jerk, false);
  check("max_abs_jerk", r.max_abs_jerk, c.max_abs_jerk, false);
  return r;
}

// Comfort, from the motion itself, each extreme of ComfortSignals against its threshold.
void AddComfortMetrics(const SimRun& run, const MetricsOptions& o, RunMetrics* out) {
  RunMetrics& m = *out;
  const ComfortReading r = ReadComfort(ComputeComfortSignals(run), o.comfort);
  m.min_lon_accel = r.min_lon_accel;
  m.max_lon_accel = r.max_lon_accel;
  m.max_abs_lat_accel = r.max_abs_lat_accel;
  m.max_abs_yaw_rate = r.max_abs_yaw_rate;
  m.max_abs_yaw_accel = r.max_abs_yaw_accel;
  m.max_abs_lon_jerk = r.max_abs_lon_jerk;
  m.max_abs_jerk = r.max_abs_jerk;
  m.comfort_violations = r.violations;
  m.comfortable = m.comfort_violations.empty();
}

// The logged ego's comfort over the run's steps, read the same way (the reference a run's
// comfort is compared with, as its progress is with the logged progress). The log holds no
// acceleration: the longitudinal one is the central difference of the logged speed |v|, the
// lateral one |v| times the central difference of the heading. Judged only when the log
// holds the ego from the start step to log_comfort_margin_s past the end step.
void AddLoggedComfort(const SimRun& run, const MetricsOptions& o, RunMetrics* out) {
  RunMetrics& m = *out;
  const auto& states = run.logged_ego.states;
  const int margin = static_cast<int>(std::lround(o.log_comfort_margin_s / run.dt_s));
  for (int k = run.start_step; k <= run.end_step + margin; ++k)
    if (k >= static_cast<int>(states.size()) || !states[k].valid) {
      char buf[200];
      std::snprintf(buf, sizeof(buf), "the log does not hold the ego at step %d (needed from step %d to %d: the run's end and %.1f s more)",
                    k, run.start_step, run.end_step + margin, o.log_comfort_margin_s);
      m.logged_comfort_unjudged = buf;
      return;
    }
  const int n = run.end_step - run.start_step + 1;
  if (n < 3) {
    m.logged_comfort_unjudged = "fewer than 3 steps";
    return;
  }
  std::vector<double> speed, heading, acc, lat;
  for (int k = run.start_step; k <= run.end_step; ++k) {
    speed.push_back(std::hypot(states[k].vx, states[k].vy));
    heading.push_back(states[k].heading);
  }
  auto central = [&](const std::vector<double>& v, int i, bool angle) {  // numpy.gradient's
    const int a = std::max(i - 1, 0), b = std::min(i + 1, n - 1);
    const double d = angle ? WrapAngle(v[b] - v[a]) : v[b] - v[a];
    return d / ((b - a) * run.dt_s);
  };
  for (int i = 0; i < n; ++i) {
    acc.push_back(central(speed, i, false));
    lat.push_back(speed[i] * central(heading, i, true));
  }
  const ComfortReading r = ReadComfort(ComfortSignalsOf(acc, lat, heading, run.dt_s), o.comfort);
  m.logged_comfortable = r.violations.empty() ? 1 : 0;
  m.logged_comfort_violations = r.violations;
}

// Planner: statuses, fallbacks and their blockers, timings.
void AddPlannerMetrics(const SimRun& run, RunMetrics* out) {
  RunMetrics& m = *out;
  std::vector<double> predict;
  for (const CycleRecord& cy : run.cycles) {
    ++m.statuses[planner::ToString(cy.status)];
    if (cy.budget_exhausted) ++m.budget_exhausted;
    if (cy.sharp_retry) ++m.sharp_retries;
    if (cy.planned_stop) ++m.planned_stops;
    if (cy.fallback != planner::FallbackKind::kNone) {
      ++m.fallbacks;
      if (!cy.verified_safe) ++m.unverified_fallbacks;
      m.blocked_cycles.push_back({cy.step, planner::ToString(cy.status), cy.blocker});
      ++m.blocker_kinds[cy.blocker.kind.empty() ? "unknown" : cy.blocker.kind];
      if (!cy.blocker.agent_id.empty()) ++m.blocking_agents[cy.blocker.agent_id];
    }
    if (!cy.limiter.kind.empty()) {
      ++m.limited_cycles;
      ++m.limiting_agents[cy.limiter.Holder()];
    }
    for (const std::string& id : cy.parked) ++m.parked_agents[id];
    m.plan_times_ms.push_back(1e3 * cy.plan_s);
    m.cycle_times_ms.push_back(1e3 * cy.cycle_s);
    predict.push_back(1e3 * cy.predict_s);
  }
  m.plan_ms = ComputePercentiles(m.plan_times_ms);
  m.cycle_ms = ComputePercentiles(m.cycle_times_ms);
  m.predict_ms = ComputePercentiles(predict);
  m.budget = run.budget;
}

}  // namespace

RunMetrics ComputeMetrics(const SimRun& run, const MetricsOptions& o) {
  if (run.ego.empty()) throw Error("closed-loop run of " + run.scenario_id + ": no ego samples");
  RunMetrics m;
  SetRunIdentity(run, &m);
  m.no_reference = run.no_reference;
  if (!m.no_reference.empty()) return m;
  AddSampleMetrics(run, o, &m);
  AddProgressMetrics(run, &m);
  AddComfortMetrics(run, o, &m);
  AddLoggedComfort(run, o, &m);
  AddPlannerMetrics(run, &m);
  return m;
}

std::string MetricsJson(const RunMetrics& m) {
  nlohmann::ordered_json j;
  j["scenario_id"] = m.scenario_id;
  j["layout"] = m.layout;
  j["rare"] = m.rare;
  j["no_reference"] = m.no_reference;
  j["ego"] = m.ego_id;
  j["predictor"] = m.predictor;
  j["planner"] = m.variant;
  j["agents"] = m.agents;
  j["reactive_agents"] = m.reactive_agents;
  j["replay_agents"] = m.replay_agents;
  j["replay_reasons"] = ReplayReasons(m.replayed_ids);
  j["replayed_agents"] = m.replayed_ids;
  if (m.agents == "sumo") {
    j["replayed_steps"] = m.replayed_steps;
    j["sumo_start_error_m"] = m.sumo_start_error_m;
  }
  j["agent_fault_collisions"] = m.agent_fault_collisions();
  j["cycles"] = m.num_cycles;
  j["duration_s"] = m.duration_s;
  j["collision"] = m.collided();
  j["at_fault_collision"] = m.at_fault_collision();
  nlohmann::ordered_json events = nlohmann::ordered_json::array();
  for (const auto& c : m.collisions)
    events.push_back({{"step", c.step}, {"t_s", c.t_s}, {"agent", c.agent_id}, {"type", c.agent_type},
                      {"kind", c.kind}, {"at_fault", c.at_fault}, {"agent_fault", c.agent_fault},
                      {"ego_out_of_lane", c.ego_out_of_lane}, {"log_overlap", c.log_overlap},
                      {"ego_speed_mps", c.ego_speed_mps}});
  j["collisions"] = events;
  j["initial_overlaps"] = m.initial_overlaps;
  j["appeared_overlaps"] = m.appeared_overlaps;
  j["min_distance_m"] = Num(m.min_distance_m);
  j["closest_agent"] = m.closest_agent;
  j["min_ttc_s"] = Num(m.min_ttc_s);
  j["ttc_below_threshold_s"] = m.ttc_below_threshold_s;
  j["off_drivable_s"] = m.off_drivable_s;
  j["progress_m"] = Num(m.progress_m);
  j["logged_progress_m"] = Num(m.logged_progress_m);
  j["progress_ratio"] = Num(m.progress_ratio);
  j["target_speed_mps"] = m.target_speed_mps;
  j["target_speed_source"] = m.target_speed_source;
  j["mean_speed_mps"] = m.mean_speed_mps;
  j["max_speed_mps"] = m.max_speed_mps;
  j["comfort"] = {{"comfortable", m.comfortable},
                  {"min_lon_accel", m.min_lon_accel},
                  {"max_lon_accel", m.max_lon_accel},
                  {"max_abs_lat_accel", m.max_abs_lat_accel},
                  {"max_abs_yaw_rate", m.max_abs_yaw_rate},
                  {"max_abs_yaw_accel", m.max_abs_yaw_accel},
                  {"max_abs_lon_jerk", m.max_abs_lon_jerk},
                  {"max_abs_jerk", m.max_abs_jerk},
                  {"violations", m.comfort_violations}};
  j["logged_comfort"] = {{"comfortable", m.logged_comfortable < 0 ? nlohmann::ordered_json() : nlohmann::ordered_json(m.logged_comfortable == 1)},
                         {"violations", m.logged_comfort_violations},
                         {"unjudged", m.logged_comfort_unjudged}};
  j["fallbacks"] = m.fallbacks;
  j["unverified_fallbacks"] = m.unverified_fallbacks;
  j["budget_exhausted"] = m.budget_exhausted;
  j["sharp_retries"] = m.sharp_retries;
  j["planned_stops"] = m.planned_stops;
  j["planner_statuses"] = m.statuses;
  j["budget"] = m.budget;
  j["blocker_kinds"] = m.blocker_kinds;
  j["blocking_agents"] = m.blocking_agents;
  nlohmann::ordered_json blocked = nlohmann::ordered_json::array();
  for (const auto& b : m.blocked_cycles)
    blocked.push_back({{"step", b.step},
                       {"status", b.status},
                       {"kind", b.blocker.kind},
                       {"agent", b.blocker.agent_id},
                       {"mode", b.blocker.mode},
                       {"t_s", b.blocker.t_s},
                       {"amount", Num(b.blocker.amount)},
                       {"detail", b.blocker.detail}});
  j["blocked_cycles"] = blocked;
  j["limited_cycles"] = m.limited_cycles;
  j["limiting_agents"] = m.limiting_agents;
  j["parked_agents"] = m.parked_agents;
  j["plan_ms"] = PercentilesJson(m.plan_ms);
  j["predict_ms"] = PercentilesJson(m.predict_ms);
  j["cycle_ms"] = PercentilesJson(m.cycle_ms);
  j["plan_times_ms"] = m.plan_times_ms;
  j["cycle_times_ms"] = m.cycle_times_ms;
  return j.dump(2);
}

RunMetrics MetricsFromJson(const std::string& text, const std::string& source) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw Error(source + ": not JSON: " + e.what());
  }
  auto field = [&](const nlohmann::json& obj, const char* key) -> const nlohmann::json& {
    if (!obj.is_object() || !obj.contains(key)) throw Error(source + ": missing field '" + key + "'");
    return obj.at(key);
  };
  auto num = [&](const nlohmann::json& obj, const char* key, double null_value) {
    const nlohmann::json& v = field(obj, key);
    if (v.is_null()) return null_value;
    if (!v.is_number()) throw Error(source + ": field '" + key + "': expected a number");
    return v.get<double>();
  };
  auto str = [&](const nlohmann::json& obj, const char* key) {
    const nlohmann::json& v = field(obj, key);
    if (!v.is_string()) throw Error(source + ": field '" + key + "': expected a string");
    return v.get<std::string>();
  };
  auto boolean = [&](const nlohmann::json& obj, const char* key) {
    const nlohmann::json& v = field(obj, key);
    if (!v.is_boolean()) throw Error(source + ": field '" + key + "': expected true or false");
    return v.get<bool>();
  };
  auto percentiles = [&](const char* key) {
    const nlohmann::json& p = field(j, key);
    return Percentiles{num(p, "p50", 0), num(p, "p90", 0), num(p, "p99", 0), num(p, "max", 0), num(p, "mean", 0)};
  };
  auto numbers = [&](const char* key) {
    std::vector<double> out;
    if (!j.contains(key)) return out;
    for (const auto& v : j.at(key)) {
      if (!v.is_number()) throw Error(source + ": field '" + key + "': expected numbers");
      out.push_back(v.get<double>());
    }
    return out;
  };
  RunMetrics m;
  m.scenario_id = str(j, "scenario_id");
  m.layout = str(j, "layout");
  m.rare = j.contains("rare") ? str(j, "rare") : "";
  m.no_reference = j.contains("no_reference") ? str(j, "no_reference") : "";
  m.ego_id = str(j, "ego");
  m.predictor = str(j, "predictor");
  m.variant = str(j, "planner");
  m.agents = j.contains("agents") ? str(j, "agents") : "log";  // runs written before issue 15
  m.reactive_agents = j.contains("reactive_agents") ? static_cast<int>(num(j, "reactive_agents", 0)) : 0;
  m.replay_agents = j.contains("replay_agents") ? static_cast<int>(num(j, "replay_agents", 0)) : 0;
  if (j.contains("replayed_agents"))
    m.replayed_ids = j.at("replayed_agents").get<std::map<std::string, std::string>>();
  m.replayed_steps = j.contains("replayed_steps") ? static_cast<int>(num(j, "replayed_steps", 0)) : 0;
  m.sumo_start_error_m = j.contains("sumo_start_error_m") ? num(j, "sumo_start_error_m", 0) : 0.0;
  m.num_cycles = static_cast<int>(num(j, "cycles", 0));
  m.duration_s = num(j, "duration_s", 0);
  for (const auto& c : field(j, "collisions")) {
    CollisionEvent e;
    e.step = static_cast<int>(num(c, "step", 0));
    e.t_s = num(c, "t_s", 0);
    e.agent_id = str(c, "agent");
    e.agent_type = str(c, "type");
    e.kind = str(c, "kind");
    e.at_fault = boolean(c, "at_fault");
    e.agent_fault = c.contains("agent_fault") && boolean(c, "agent_fault");
    e.ego_out_of_lane = c.contains("ego_out_of_lane") && boolean(c, "ego_out_of_lane");
    e.log_overlap = c.contains("log_overlap") && boolean(c, "log_overlap");
    e.ego_speed_mps = num(c, "ego_speed_mps", 0);
    m.collisions.push_back(e);
  }
  if (j.contains("initial_overlaps")) m.initial_overlaps = j.at("initial_overlaps").get<std::vector<std::string>>();
  if (j.contains("appeared_overlaps")) m.appeared_overlaps = j.at("appeared_overlaps").get<std::vector<std::string>>();
  m.min_distance_m = num(j, "min_distance_m", kInfinity);
  m.closest_agent = str(j, "closest_agent");
  m.min_ttc_s = num(j, "min_ttc_s", kInfinity);
  m.ttc_below_threshold_s = num(j, "ttc_below_threshold_s", 0);
  m.off_drivable_s = num(j, "off_drivable_s", 0);
  m.progress_m = num(j, "progress_m", 0);
  m.logged_progress_m = num(j, "logged_progress_m", std::numeric_limits<double>::quiet_NaN());
  m.progress_ratio = num(j, "progress_ratio", std::numeric_limits<double>::quiet_NaN());
  m.target_speed_mps = num(j, "target_speed_mps", 0);
  if (j.contains("target_speed_source")) m.target_speed_source = str(j, "target_speed_source");  // older files: none
  m.mean_speed_mps = num(j, "mean_speed_mps", 0);
  m.max_speed_mps = num(j, "max_speed_mps", 0);
  const nlohmann::json& c = field(j, "comfort");
  m.comfortable = boolean(c, "comfortable");
  m.min_lon_accel = num(c, "min_lon_accel", 0);
  m.max_lon_accel = num(c, "max_lon_accel", 0);
  m.max_abs_lat_accel = num(c, "max_abs_lat_accel", 0);
  m.max_abs_yaw_rate = num(c, "max_abs_yaw_rate", 0);
  m.max_abs_yaw_accel = num(c, "max_abs_yaw_accel", 0);
  m.max_abs_lon_jerk = num(c, "max_abs_lon_jerk", 0);
  m.max_abs_jerk = num(c, "max_abs_jerk", 0);
  m.comfort_violations = field(c, "violations").get<std::vector<std::string>>();
  if (j.contains("logged_comfort")) {  // older files: none (not judged)
    const nlohmann::json& l = field(j, "logged_comfort");
    const nlohmann::json& lc = field(l, "comfortable");
    if (!lc.is_null()) m.logged_comfortable = boolean(l, "comfortable") ? 1 : 0;
    m.logged_comfort_violations = field(l, "violations").get<std::vector<std::string>>();
    m.logged_comfort_unjudged = str(l, "unjudged");
  }
  m.fallbacks = static_cast<int>(num(j, "fallbacks", 0));
  m.unverified_fallbacks = static_cast<int>(num(j, "unverified_fallbacks", 0));
  m.budget_exhausted = j.contains("budget_exhausted") ? static_cast<int>(num(j, "budget_exhausted", 0)) : 0;
  m.sharp_retries = j.contains("sharp_retries") ? static_cast<int>(num(j, "sharp_retries", 0)) : 0;
  m.planned_stops = j.contains("planned_stops") ? static_cast<int>(num(j, "planned_stops", 0)) : 0;
  if (j.contains("planner_statuses")) m.statuses = j.at("planner_statuses").get<std::map<std::string, int>>();
  if (j.contains("budget") && j.at("budget").is_string()) m.budget = j.at("budget").get<std::string>();
  if (j.contains("blocker_kinds")) m.blocker_kinds = j.at("blocker_kinds").get<std::map<std::string, int>>();
  if (j.contains("blocking_agents")) m.blocking_agents = j.at("blocking_agents").get<std::map<std::string, int>>();
  if (j.contains("blocked_cycles"))
    for (const auto& b : j.at("blocked_cycles")) {
      RunMetrics::BlockedCycle c;
      c.step = static_cast<int>(num(b, "step", 0));
      c.status = b.value("status", "");
      c.blocker.kind = b.value("kind", "");
      c.blocker.agent_id = b.value("agent", "");
      c.blocker.mode = static_cast<int>(num(b, "mode", -1));
      c.blocker.t_s = num(b, "t_s", 0);
      c.blocker.amount = num(b, "amount", 0);
      c.blocker.detail = b.value("detail", "");
      m.blocked_cycles.push_back(c);
    }
  m.limited_cycles = j.contains("limited_cycles") ? static_cast<int>(num(j, "limited_cycles", 0)) : 0;
  if (j.contains("limiting_agents")) m.limiting_agents = j.at("limiting_agents").get<std::map<std::string, int>>();
  if (j.contains("parked_agents")) m.parked_agents = j.at("parked_agents").get<std::map<std::string, int>>();
  m.plan_ms = percentiles("plan_ms");
  m.predict_ms = percentiles("predict_ms");
  m.cycle_ms = percentiles("cycle_ms");
  m.plan_times_ms = numbers("plan_times_ms");
  m.cycle_times_ms = numbers("cycle_times_ms");
  return m;
}

std::string TraceCsv(const SimRun& run) {
  const ComfortSignals c = ComputeComfortSignals(run);
  auto quoted = [](const std::string& text) {  // RFC 4180: quotes doubled inside quotes
    std::string q = "\"";
    for (char ch : text) q += ch == '"' ? std::string("\"\"") : std::string(1, ch);
    return q + "\"";
  };
  std::ostringstream out;
  out << "step,t_s,x,y,heading,v,acceleration,jerk,steering,yaw_rate,"
         "lon_accel,lon_jerk,lat_accel,yaw_accel,status,fallback,verified,warm,branches,sqp_iterations,"
         "qp_iterations,sharp,blocker,agents,modes,qp_rows,stop,limiter,limiter_t_s\n";
  char buf[512];
  for (size_t k = 0; k < run.ego.size(); ++k) {
    const EgoSample& e = run.ego[k];
    std::snprintf(buf, sizeof(buf), "%d,%.2f,%.3f,%.3f,%.5f,%.4f,%.4f,%.4f,%.5f,%.5f,%.4f,%.4f,%.4f,%.4f,", e.step,
                  e.t_s, e.x, e.y, e.heading, e.v, e.acceleration, e.jerk, e.steering, e.yaw_rate, c.lon[k],
                  c.lon_jerk[k], c.lat[k], c.yaw_accel[k]);
    out << buf;
    if (k < run.cycles.size()) {
      const CycleRecord& cy = run.cycles[k];
      out << planner::ToString(cy.status) << "," << planner::ToString(cy.fallback) << ","
          << (cy.verified_safe ? 1 : 0) << "," << (cy.warm_started ? 1 : 0) << "," << cy.branches << ","
          << cy.sqp_iterations << "," << cy.qp_iterations << "," << (cy.sharp_retry ? 1 : 0) << ","
          << (cy.blocker.kind.empty() ? "" : quoted(cy.blocker.Describe()));
      out << "," << cy.num_agents << "," << cy.num_modes << "," << cy.qp_rows << "," << (cy.planned_stop ? 1 : 0);
      const planner::Blocker& l = cy.limiter;
      if (l.kind.empty()) {
        out << ",,";
      } else {
        std::snprintf(buf, sizeof(buf), ",%s,%.1f", quoted(l.Holder()).c_str(), l.t_s);
        out << buf;
      }
    } else {
      out << ",,,,,,,,,,,,,,";  // the last sample: no cycle planned from it
    }
    out << "\n";
  }
  return out.str();
}

std::string TimingCsv(const SimRun& run) {
  std::ostringstream out;
  out << "step,cycle_ms,predict_ms,plan_ms,qp_ms,setup_ms,check_ms,sqp_iterations,qp_iterations,qp_rows\n";
  char buf[256];
  for (const CycleRecord& cy : run.cycles) {
    std::snprintf(buf, sizeof(buf), "%d,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%d,%d,%d\n", cy.step, 1e3 * cy.cycle_s,
                  1e3 * cy.predict_s, 1e3 * cy.plan_s, 1e3 * cy.qp_s, 1e3 * cy.setup_s, 1e3 * cy.check_s,
                  cy.sqp_iterations, cy.qp_iterations, cy.qp_rows);
    out << buf;
  }
  return out.str();
}

std::string MetricsLine(const RunMetrics& m) {
  char buf[400];
  if (!m.no_reference.empty()) {
    std::snprintf(buf, sizeof(buf), "%-12.12s %-18.18s %-11s not driven, no reference: %s", m.scenario_id.c_str(),
                  m.predictor.c_str(), m.variant.c_str(), m.no_reference.c_str());
    return buf;
  }
  std::snprintf(buf, sizeof(buf),
                "%-12.12s %-18.18s %-11s %s  min dist %5.2f m  min TTC %5s s  progress %5.1f m%s  "
                "off-road %.1f s  %s  fallbacks %d/%d  plan p50 %.1f ms",
                m.scenario_id.c_str(), m.predictor.c_str(), m.variant.c_str(),
                m.collided() ? (m.at_fault_collision() ? "COLLISION(at fault)" : "collision(not at fault)")
                             : "no collision",
                m.min_distance_m,
                std::isfinite(m.min_ttc_s) ? std::to_string(m.min_ttc_s).substr(0, 4).c_str() : "inf",
                m.progress_m,
                std::isfinite(m.progress_ratio) ? (" (" + std::to_string(m.progress_ratio).substr(0, 4) + " x log)").c_str() : "",
                m.off_drivable_s,
                (std::string(m.comfortable ? "comfortable" : "uncomfortable") +
                 (m.logged_comfortable < 0 ? "" : m.logged_comfortable ? " (log: comfortable)" : " (log: uncomfortable)"))
                    .c_str(),
                m.fallbacks, m.num_cycles, m.plan_ms.p50);
  std::string line = buf;
  // What held most of the plans (PlanSummary::limiter), when any row did.
  const auto most = std::max_element(m.limiting_agents.begin(), m.limiting_agents.end(),
                                     [](const auto& a, const auto& b) { return a.second < b.second; });
  if (most != m.limiting_agents.end())
    line += "  held by " + most->first + " in " + std::to_string(most->second) + "/" + std::to_string(m.num_cycles);
  return line;
}

std::vector<AggregateRow> Aggregate(const std::vector<RunMetrics>& runs) {
  std::vector<AggregateRow> rows;
  struct Acc {
    double min_dist = 0, ratio = 0;
    int dist_n = 0, ratio_n = 0, cycles = 0, fallbacks = 0;
    int logged_comfortable = 0, comfortable_where_logged = 0;
    std::vector<double> plan, cycle;
  };
  std::vector<Acc> acc;
  for (const RunMetrics& m : runs) {
    size_t i = 0;
    while (i < rows.size() &&
           !(rows[i].predictor == m.predictor && rows[i].variant == m.variant && rows[i].agents == m.agents))
      ++i;
    if (i == rows.size()) {
      rows.push_back({});
      rows.back().predictor = m.predictor;
      rows.back().variant = m.variant;
      rows.back().agents = m.agents;
      acc.push_back({});
    }
    AggregateRow& r = rows[i];
    Acc& a = acc[i];
    if (!m.no_reference.empty()) {
      ++r.no_reference_runs;
      continue;
    }
    ++r.runs;
    r.collision_runs += m.collided();
    r.at_fault_runs += m.at_fault_collision();
    r.agent_fault_runs += m.agent_fault_collisions() > 0;
    if (std::isfinite(m.min_distance_m)) a.min_dist += m.min_distance_m, ++a.dist_n;
    r.ttc_violation_rate += m.ttc_below_threshold_s > 0;  // TTC fell below the run's threshold
    r.mean_progress_m += m.progress_m;
    if (std::isfinite(m.progress_ratio)) a.ratio += m.progress_ratio, ++a.ratio_n;
    r.off_drivable_rate += m.off_drivable_s > 0;
    r.comfortable_rate += m.comfortable;
    if (m.logged_comfortable >= 0) {
      ++r.logged_comfort_runs;
      if (m.logged_comfortable == 1) ++a.logged_comfortable, a.comfortable_where_logged += m.comfortable;
    }
    r.mean_speed_mps += m.mean_speed_mps;
    a.cycles += m.num_cycles;
    a.fallbacks += m.fallbacks;
    a.plan.insert(a.plan.end(), m.plan_times_ms.begin(), m.plan_times_ms.end());
    a.cycle.insert(a.cycle.end(), m.cycle_times_ms.begin(), m.cycle_times_ms.end());
  }
  for (size_t i = 0; i < rows.size(); ++i) {
    AggregateRow& r = rows[i];
    const Acc& a = acc[i];
    const double n = std::max(r.runs, 1);
    r.mean_min_distance_m = a.dist_n ? a.min_dist / a.dist_n : kInfinity;
    r.ttc_violation_rate /= n;
    r.mean_progress_m /= n;
    r.mean_progress_ratio = a.ratio_n ? a.ratio / a.ratio_n : std::numeric_limits<double>::quiet_NaN();
    r.off_drivable_rate /= n;
    r.comfortable_rate /= n;
    const double nan = std::numeric_limits<double>::quiet_NaN();
    r.logged_comfortable_rate = r.logged_comfort_runs ? static_cast<double>(a.logged_comfortable) / r.logged_comfort_runs : nan;
    r.comfortable_where_logged_rate =
        a.logged_comfortable ? static_cast<double>(a.comfortable_where_logged) / a.logged_comfortable : nan;
    r.mean_speed_mps /= n;
    r.fallback_rate = a.cycles ? static_cast<double>(a.fallbacks) / a.cycles : 0.0;
    const Percentiles p = ComputePercentiles(a.plan);
    r.plan_p50_ms = p.p50;
    r.plan_p90_ms = p.p90;
    r.plan_max_ms = p.max;
    r.cycle_p50_ms = ComputePercentiles(a.cycle).p50;
  }
  return rows;
}

std::string AggregateTable(const std::vector<AggregateRow>& rows) {
  std::ostringstream out;
  char buf[400];
  std::snprintf(buf, sizeof(buf), "%-20s %-11s %-6s %5s %9s %9s %9s %8s %8s %9s %7s %8s %7s %7s %7s %9s %9s\n",
                "predictor", "planner", "agents", "runs", "collide", "at-fault", "agent-flt", "mindist", "TTC<.95",
                "progress", "x log", "offroad", "comfort", "log cmf", "fallbk", "plan p50", "plan p90");
  out << buf;
  for (const AggregateRow& r : rows) {
    char logged_cmf[16] = "-";  // the logged ego's comfortable share, where judged
    if (std::isfinite(r.logged_comfortable_rate)) std::snprintf(logged_cmf, sizeof(logged_cmf), "%.1f%%", 100.0 * r.logged_comfortable_rate);
    std::snprintf(buf, sizeof(buf),
                  "%-20.20s %-11s %-6s %5d %8.1f%% %8.1f%% %8.1f%% %7.2fm %7.1f%% %8.1fm %7.2f %7.1f%% %6.1f%% %7s %6.1f%% "
                  "%7.2fms %7.2fms\n",
                  r.predictor.c_str(), r.variant.c_str(), r.agents.c_str(), r.runs, 100.0 * r.collision_runs / std::max(r.runs, 1),
                  100.0 * r.at_fault_runs / std::max(r.runs, 1), 100.0 * r.agent_fault_runs / std::max(r.runs, 1), r.mean_min_distance_m, 100.0 * r.ttc_violation_rate,
                  r.mean_progress_m, r.mean_progress_ratio, 100.0 * r.off_drivable_rate,
                  100.0 * r.comfortable_rate, logged_cmf, 100.0 * r.fallback_rate, r.plan_p50_ms, r.plan_p90_ms);
    out << buf;
  }
  for (const AggregateRow& r : rows)
    if (r.no_reference_runs > 0)
      out << r.predictor << " " << r.variant << " " << r.agents << ": " << r.no_reference_runs
          << " more run(s) not driven for want of a reference (their metrics.json say why)\n";
  return out.str();
}

std::vector<RunMetrics> RareRuns(const std::vector<RunMetrics>& runs) {
  std::vector<RunMetrics> rare;
  for (const RunMetrics& m : runs)
    if (!m.rare.empty() && m.rare != "none") rare.push_back(m);
  return rare;
}

namespace {

nlohmann::ordered_json RowsJson(const std::vector<AggregateRow>& rows) {
  nlohmann::ordered_json table = nlohmann::ordered_json::array();
  for (const AggregateRow& r : rows)
    table.push_back({{"predictor", r.predictor},
                     {"planner", r.variant},
                     {"agents", r.agents},
                     {"runs", r.runs},
                     {"no_reference_runs", r.no_reference_runs},
                     {"collision_rate", static_cast<double>(r.collision_runs) / std::max(r.runs, 1)},
                     {"at_fault_collision_rate", static_cast<double>(r.at_fault_runs) / std::max(r.runs, 1)},
                     {"collision_runs", r.collision_runs},
                     {"at_fault_runs", r.at_fault_runs},
                     {"agent_fault_runs", r.agent_fault_runs},
                     {"mean_min_distance_m", Num(r.mean_min_distance_m)},
                     {"ttc_violation_rate", r.ttc_violation_rate},
                     {"mean_progress_m", r.mean_progress_m},
                     {"mean_progress_ratio", Num(r.mean_progress_ratio)},
                     {"off_drivable_rate", r.off_drivable_rate},
                     {"comfortable_rate", r.comfortable_rate},
                     {"logged_comfort_runs", r.logged_comfort_runs},
                     {"logged_comfortable_rate", Num(r.logged_comfortable_rate)},
                     {"comfortable_where_logged_rate", Num(r.comfortable_where_logged_rate)},
                     {"mean_speed_mps", r.mean_speed_mps},
                     {"fallback_rate", r.fallback_rate},
                     {"plan_p50_ms", r.plan_p50_ms},
                     {"plan_p90_ms", r.plan_p90_ms},
                     {"plan_max_ms", r.plan_max_ms},
                     {"cycle_p50_ms", r.cycle_p50_ms}});
  return table;
}

}  // namespace

std::string AggregateJson(const std::vector<AggregateRow>& rows, const std::vector<RunMetrics>& runs) {
  nlohmann::ordered_json j;
  j["aggregate"] = RowsJson(rows);
  const std::vector<RunMetrics> rare = RareRuns(runs);
  if (!rare.empty()) j["aggregate_rare"] = RowsJson(Aggregate(rare));
  nlohmann::ordered_json list = nlohmann::ordered_json::array();
  for (const RunMetrics& m : runs) list.push_back(nlohmann::ordered_json::parse(MetricsJson(m)));
  j["runs"] = list;
  return j.dump(2) + "\n";
}

std::string AggregateCsv(const std::vector<RunMetrics>& runs) {
  std::ostringstream out;
  out << "scenario_id,layout,rare,predictor,planner,agents,cycles,collision,at_fault_collision,agent_fault_collisions,"
         "min_distance_m,min_ttc_s,"
         "ttc_below_threshold_s,off_drivable_s,progress_m,progress_ratio,mean_speed_mps,comfortable,"
         "max_abs_lon_jerk,max_abs_lat_accel,fallbacks,plan_p50_ms,plan_p90_ms,plan_max_ms,no_reference\n";
  auto num = [](double x) { return std::isfinite(x) ? std::to_string(x) : std::string(); };
  auto text = [](const std::string& s) {  // RFC 4180: quoted when it holds a comma, quote or line break
    if (s.find_first_of(",\"\r\n") == std::string::npos) return s;
    std::string q = "\"";
    for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
    return q + "\"";
  };
  for (const RunMetrics& m : runs)
    out << m.scenario_id << "," << m.layout << "," << m.rare << "," << m.predictor << "," << m.variant << ","
        << m.agents << "," << m.num_cycles << "," << m.collided() << "," << m.at_fault_collision() << ","
        << m.agent_fault_collisions() << "," << num(m.min_distance_m) << ","
        << num(m.min_ttc_s) << "," << num(m.ttc_below_threshold_s) << "," << num(m.off_drivable_s) << ","
        << num(m.progress_m) << "," << num(m.progress_ratio) << "," << num(m.mean_speed_mps) << ","
        << m.comfortable << "," << (m.logged_comfortable < 0 ? std::string() : std::to_string(m.logged_comfortable)) << ","
        << num(m.max_abs_lon_jerk) << "," << num(m.max_abs_lat_accel) << ","
        << m.fallbacks << "," << num(m.plan_ms.p50) << "," << num(m.plan_ms.p90) << "," << num(m.plan_ms.max)
        << "," << text(m.no_reference) << "\n";
  return out.str();
}

}  // namespace cogdrive::sim
