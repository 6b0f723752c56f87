#include "cogdrive/planner/safety.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "cogdrive/map/polyline.h"

namespace cogdrive::planner {

bool EgoResponsible(Vec2 ego_center, Vec2 ego_forward, double ego_v, double ego_length_m,
                    Vec2 agent_center, double agent_speed_mps, const Responsibility& rule,
                    bool stopped_excuse) {
  if (stopped_excuse && rule.excuse_stopped_ego && ego_v < rule.stopped_speed_mps) return false;
  if (agent_speed_mps < rule.moving_speed_mps) return true;
  if (!rule.excuse_followers) return true;
  const Vec2 d = agent_center - ego_center;
  const double along = d.x * ego_forward.x + d.y * ego_forward.y;
  return along >= -0.25 * ego_length_m;
}

void RightOfWay::ExcuseAgent(int agent) {
  for (int k = 0; k < num_modes; ++k) {
    const size_t i = static_cast<size_t>(agent) * num_modes + k;
    if (i >= excused_from_s.size()) return;
    excused_from_s[i] = 0.0;
    waits[i] = 0;  // sized as excused_from_s
  }
}

std::vector<Contact> Contacts(const JointForecast& f, const EgoState& ego, const EgoGeometry& geometry,
                              const Responsibility& rule) {
  std::vector<Contact> out(f.agents.size());
  if (f.NumSteps() == 0) return out;
  const double t = f.dt_s;
  const double v = std::max(0.0, ego.v);
  const Vec2 c{ego.x + v * t * std::cos(ego.heading), ego.y + v * t * std::sin(ego.heading)};
  const BoxFrame box = BoxFrame::Of({c, ego.heading, geometry.length_m, geometry.width_m});
  const Vec2 forward = box.axes[0];
  for (size_t a = 0; a < f.agents.size(); ++a) {
    Contact& o = out[a];
    bool all_blameless = true;
    for (int k = 0; k < f.NumModes(); ++k) {
      const ForecastState s = f.At(static_cast<int>(a), k, t);
      const double gap = SeparateBoxes(box, BoxFrame::Of(ForecastBox(f.agents[a], s))).distance;
      const double along = Dot(Vec2{s.x, s.y} - c, forward);  // its centre ahead of the ego's, m
      o.clearance_m = std::min(o.clearance_m, gap);
      if (gap < kContactReleaseM && along >= -0.25 * geometry.length_m) o.behind = false;
      if (gap >= 0.0) continue;
      // Seen first mid-contact (a track that starts inside the ego, a rear-ender at 10 Hz):
      // an agent from behind the ego's centre, faster along the ego's heading, drives into it.
      const double speed = ForecastSpeed(f, static_cast<int>(a), k, t);
      const bool overtaking = along < 0.0 && speed * std::cos(s.heading - ego.heading) > v + rule.moving_speed_mps;
      if (!overtaking && EgoResponsible(c, forward, v, geometry.length_m, {s.x, s.y}, speed, rule, true))
        all_blameless = false;
    }
    o.blameless = o.clearance_m < 0.0 && all_blameless;
  }
  return out;
}

OrientedBox ForecastBox(const AgentForecastTrack& agent, const ForecastState& s) {
  return {{s.x, s.y}, s.heading, agent.length_m, agent.width_m};
}

namespace {

// Half extent of a box (length l, width w) across a line at relative heading rel.
double HalfExtentAcross(double l, double w, double rel) {
  return 0.5 * (l * std::abs(std::sin(rel)) + w * std::abs(std::cos(rel)));
}

// Heading of the polyline's segment a projection fell on.
double SegmentHeading(const Polyline& line, const Projection& pr) {
  const Vec2 d = line[pr.segment + 1] - line[pr.segment];
  return std::atan2(d.y, d.x);
}

}  // namespace

RightOfWay YieldingModes(const JointForecast& f, const Polyline& cl, double strip_half_width_m,
                         Vec2 ego_position, const Responsibility& rule) {
  RightOfWay row;
  row.num_modes = f.NumModes();
  row.excused_from_s.assign(f.agents.size() * static_cast<size_t>(row.num_modes), kInf);
  row.waits.assign(row.excused_from_s.size(), 0);
  if (!rule.excuse_yielding || cl.size() < 2 || !(rule.yield_deceleration_mps2 > 0.0)) return row;
  const double kOncomingCos = std::cos(135.0 * M_PI / 180.0);
  // Turning towards the ego's path by 10 deg (its velocity's share across the path, in the
  // path's frame where the agent starts, grows by sin 10 deg towards it), or moving across by
  // kLeaveM towards it: the agent leaves its line (a straight car on a path that bends
  // towards it does neither). Half of each: where it starts to.
  const double kTurn = std::sin(10.0 * M_PI / 180.0), kLeaveM = 0.5;
  const double length = Length(cl);
  const IndexedPolyline path(cl);  // every agent step is projected onto it
  const double s_ego = path.Project(ego_position).s;
  auto inside = [&](const Projection& pr, double half_extent) {
    return pr.s > 0.0 && pr.s < length && std::abs(pr.lateral) - half_extent < strip_half_width_m;
  };
  for (size_t a = 0; a < f.agents.size(); ++a) {
    const AgentForecastTrack& agent = f.agents[a];
    if (agent.length_m < rule.min_yielding_length_m) continue;
    for (int k = 0; k < row.num_modes; ++k) {
      const std::vector<ForecastState>& states = agent.modes[k];
      if (states.size() < 2) continue;
      const ForecastState& s0 = states[0];
      const Projection p0 = path.Project({s0.x, s0.y});
      if (p0.s <= s_ego) continue;  // not ahead of the ego
      const double theta0 = SegmentHeading(cl, p0);
      const double rel0 = WrapAngle(s0.heading - theta0);
      const Vec2 normal0{-std::sin(theta0), std::cos(theta0)};
      const double v0 = std::hypot(states[1].x - s0.x, states[1].y - s0.y) / f.dt_s;
      const double side = p0.lateral > 0.0 ? 1.0 : -1.0;
      double& from = row.excused_from_s[a * row.num_modes + k];
      // Waiting (parked, or at a side road; its centre outside the strip: not a queue ahead
      // in the lane) or oncoming in its own lane; nothing else is excused.
      const bool waiting = v0 < rule.moving_speed_mps;
      row.waits[a * row.num_modes + k] = waiting;
      if (waiting ? std::abs(p0.lateral) < strip_half_width_m
                  : inside(p0, HalfExtentAcross(agent.length_m, agent.width_m, rel0)) ||
                        std::cos(rel0) > kOncomingCos)
        continue;
      // Excused when it enters the strip by leaving its line towards the ego (a parked car
      // already reaching into the lane must pull out), while it could still stop before.
      const double stop_m = v0 * v0 / (2.0 * rule.yield_deceleration_mps2);
      const double sin_rel0 = std::sin(rel0);
      double s_prev = p0.s;
      size_t turn_start = 0;  // the first step it starts to leave its line
      for (size_t n = 1; n < states.size(); ++n) {
        const ForecastState& s = states[n];
        const double towards = side * Dot(Vec2{s0.x - s.x, s0.y - s.y}, normal0);
        // How far it turned towards the ego's path (computed where it is read: before the
        // turn's start is known, and at the entry).
        auto turned = [&] { return -side * (std::sin(s.heading - theta0) - sin_rel0); };
        if (turn_start == 0 && (towards > 0.5 * kLeaveM || turned() > 0.5 * kTurn)) turn_start = n;
        // Near the previous step's projection: a step moves the agent a few metres at most.
        const Projection p = path.ProjectWithin({s.x, s.y}, s_prev - 20.0, s_prev + 20.0);
        if (!std::isfinite(p.distance)) continue;
        s_prev = p.s;
        if (std::abs(p.lateral) > 30.0) continue;  // far from the centreline: cannot be inside
        const double rel = WrapAngle(s.heading - SegmentHeading(cl, p));
        if (!inside(p, HalfExtentAcross(agent.length_m, agent.width_m, rel))) continue;
        const bool leaves = towards > kLeaveM || turned() > kTurn;
        if (waiting && !leaves) continue;  // inside without pulling out (yet): not its entry
        // The entry: excused from the step it started to leave its line, if it has driven
        // its stopping distance by then.
        if (leaves) {
          double path_m = 0.0;
          for (size_t j = 1; j <= n; ++j)
            path_m += std::hypot(states[j].x - states[j - 1].x, states[j].y - states[j - 1].y);
          if (path_m >= stop_m) from = (std::min(turn_start, n) + 1) * f.dt_s;
        }
        break;
      }
    }
  }
  return row;
}

double ForecastSpeed(const JointForecast& f, int agent, int mode, double t_s) {
  const double h = 0.5 * f.dt_s;
  const double t0 = std::max(t_s - h, f.dt_s), t1 = std::max(t_s + h, t0 + f.dt_s);
  const std::vector<ForecastState>& states = f.agents[agent].modes[mode];
  const Vec2 a = InterpolatePosition(states, f.dt_s, t0), b = InterpolatePosition(states, f.dt_s, t1);
  return std::hypot(b.x - a.x, b.y - a.y) / (t1 - t0);
}

namespace {
// The gap between the ego's box at point p (`ego`, half diagonal `reach`) and agent a's
// mode k, when it is below `below` and the ego is responsible for it (Responsibility, right
// of way); else +inf. The centre is tested first (the same interpolation as At's), the whole
// state only for a pair that can be below.
double ResponsibleGap(const BoxFrame& ego, double reach, const TrajectoryPoint& p, const JointForecast& forecast,
                      size_t a, int k, const EgoGeometry& geometry, const Responsibility& rule,
                      const RightOfWay* right_of_way, double below) {
  const AgentForecastTrack& agent = forecast.agents[a];
  const RightOfWay::View view =
      right_of_way ? right_of_way->Seen(static_cast<int>(a), k, p.t) : RightOfWay::View{true, p.t, false};
  if (!view.checked) return kInf;
  const double agent_reach = 0.5 * std::hypot(agent.length_m, agent.width_m);
  const Vec2 c = InterpolatePosition(agent.modes[k], forecast.dt_s, view.at_s);
  if (Distance(ego.center, c) - reach - agent_reach >= below) return kInf;
  const ForecastState s = forecast.At(static_cast<int>(a), k, view.at_s);
  const double gap = SeparateBoxes(ego, BoxFrame::Of(ForecastBox(agent, s))).distance;
  if (gap >= below) return kInf;
  if (!EgoResponsible(ego.center, ego.axes[0], p.v, geometry.length_m, {s.x, s.y},
                      view.standing ? 0.0 : ForecastSpeed(forecast, static_cast<int>(a), k, p.t), rule, true))
    return kInf;
  return gap;
}
}  // namespace

SafetyReport SafetyCheck(const Trajectory& trajectory, const JointForecast& forecast,
                         const EgoGeometry& geometry, const std::vector<int>& modes,
                         double t_begin, double t_end, const Responsibility& rule,
                         const RightOfWay* right_of_way) {
  SafetyReport report;
  std::vector<int> all;
  const std::vector<int>* list = &modes;
  if (modes.empty()) {
    for (int k = 0; k < forecast.NumModes(); ++k) all.push_back(k);
    list = &all;
  }
  const double reach = 0.5 * std::hypot(geometry.length_m, geometry.width_m);
  for (const TrajectoryPoint& p : trajectory) {
    if (p.t < t_begin - 1e-9 || p.t > t_end + 1e-9) continue;
    const BoxFrame ego = BoxFrame::Of({{p.x, p.y}, p.heading, geometry.length_m, geometry.width_m});
    for (size_t a = 0; a < forecast.agents.size(); ++a) {
      for (int k : *list) {
        const double gap = ResponsibleGap(ego, reach, p, forecast, a, k, geometry, rule, right_of_way,
                                          report.min_clearance_m);
        if (!(gap < report.min_clearance_m)) continue;
        report.min_clearance_m = gap;
        report.worst_agent = static_cast<int>(a);
        report.worst_mode = k;
        report.worst_time_s = p.t;
      }
    }
  }
  report.collision_free = !(report.min_clearance_m < 0.0);
  return report;
}

CollisionRisk ExpectedCollisions(const Trajectory& trajectory, const JointForecast& forecast,
                                 const EgoGeometry& geometry, const Responsibility& rule,
                                 const RightOfWay* right_of_way) {
  CollisionRisk risk;
  const double reach = 0.5 * std::hypot(geometry.length_m, geometry.width_m);
  std::vector<BoxFrame> ego;
  ego.reserve(trajectory.size());
  for (const TrajectoryPoint& p : trajectory)
    ego.push_back(BoxFrame::Of({{p.x, p.y}, p.heading, geometry.length_m, geometry.width_m}));
  for (size_t a = 0; a < forecast.agents.size(); ++a) {
    const std::vector<double>& prob = forecast.agents[a].Probabilities(forecast.mode_probabilities);
    for (int k = 0; k < forecast.NumModes(); ++k) {
      for (size_t i = 0; i < trajectory.size(); ++i) {
        const TrajectoryPoint& p = trajectory[i];
        if (!(ResponsibleGap(ego[i], reach, p, forecast, a, k, geometry, rule, right_of_way, 0.0) < 0.0)) continue;
        risk.expected_collisions += static_cast<size_t>(k) < prob.size() ? prob[k] : 0.0;
        risk.first_contact_s = std::min(risk.first_contact_s, p.t);
        ++risk.colliding_modes;
        break;
      }
    }
  }
  return risk;
}

LimitReport CheckLimits(const Trajectory& trajectory, const VehicleLimits& limits,
                        const EgoGeometry& geometry, double tolerance) {
  LimitReport r;
  const double steer_max = SteeringBound(limits, geometry);
  auto note = [&r, tolerance](double margin, const char* what, double t) {
    if (margin < -tolerance && r.first_violation.empty()) {
      char buf[96];
      std::snprintf(buf, sizeof(buf), "%s at t=%.2f s (by %.3g)", what, t, -margin);
      r.first_violation = buf;
    }
    return margin;
  };
  for (size_t i = 0; i < trajectory.size(); ++i) {
    const TrajectoryPoint& p = trajectory[i];
    double m = std::min(p.v, limits.max_speed_mps - p.v);
    r.speed_margin = std::min(r.speed_margin, note(m, "speed", p.t));
    m = std::min(limits.max_acceleration - p.acceleration, p.acceleration + limits.max_deceleration);
    r.acceleration_margin = std::min(r.acceleration_margin, note(m, "acceleration", p.t));
    m = steer_max - std::abs(p.steering);
    r.steering_margin = std::min(r.steering_margin, note(m, "steering", p.t));
    if (i > 0) {  // the lateral-acceleration bound at this speed (reachable from the last point)
      const TrajectoryPoint& o = trajectory[i - 1];
      m = SteeringBoundAt(limits, geometry, p.v, o.steering, p.t - o.t) - std::abs(p.steering);
      r.steering_margin = std::min(r.steering_margin, note(m, "lateral acceleration", p.t));
    }
    m = limits.max_curvature - std::abs(std::tan(p.steering)) / geometry.wheelbase_m;
    r.curvature_margin = std::min(r.curvature_margin, note(m, "curvature", p.t));
    if (i + 1 < trajectory.size()) {
      const TrajectoryPoint& q = trajectory[i + 1];
      const double dt = q.t - p.t;
      double jerk = std::abs(p.jerk), rate = std::abs(p.steering_rate);
      if (dt > 0) {
        jerk = std::max(jerk, std::abs(q.acceleration - p.acceleration) / dt);
        rate = std::max(rate, std::abs(q.steering - p.steering) / dt);
      }
      r.jerk_margin = std::min(r.jerk_margin, note(limits.max_jerk - jerk, "jerk", p.t));
      r.steering_rate_margin = std::min(
          r.steering_rate_margin, note(limits.max_steering_rate - rate, "steering rate", p.t));
    }
  }
  r.within_limits = r.first_violation.empty();
  return r;
}

Trajectory MaxBrakingAlongPath(const EgoState& ego, const Polyline& path, int num_steps,
                               double dt, const VehicleLimits& limits,
                               const EgoGeometry& geometry) {
  Trajectory out;
  out.reserve(num_steps + 1);
  const Projection proj = Project(path, {ego.x, ego.y});
  const double offset = proj.lateral;
  const double J = limits.max_jerk, dec = limits.max_deceleration;
  const double steer_max = SteeringBound(limits, geometry);
  // Speed lost while ramping acceleration a < 0 back to 0 at the jerk limit (discrete).
  auto ramp_loss = [&](double a) {
    double loss = 0.0;
    for (int k = 0; k < 1000 && a < 0; ++k, a += J * dt) loss -= dt * a;
    return loss;
  };
  double v = std::max(0.0, ego.v);
  double a = std::clamp(ego.acceleration, -dec, limits.max_acceleration);
  double steering = std::clamp(ego.steering, -steer_max, steer_max);
  TrajectoryPoint p;
  p.t = 0.0;
  p.x = ego.x;
  p.y = ego.y;
  p.v = v;
  p.heading = ego.heading;
  p.acceleration = a;
  p.steering = steering;
  for (int i = 0; i <= num_steps; ++i) {
    // Next acceleration: brake at the jerk limit, ease off in time to stop with a = 0.
    double a_next;
    if (v <= 1e-9) {
      a_next = std::clamp(0.0, a - J * dt, a + J * dt);
    } else if (v + dt * a <= ramp_loss(a + J * dt) + 1e-9) {
      a_next = std::min(0.0, a + J * dt);
    } else {
      a_next = std::max(-dec, a - J * dt);
    }
    double v_next = v + dt * a;
    if (v_next < 0.0) v_next = 0.0;
    if (v_next == 0.0) a_next = std::clamp(0.0, a - J * dt, a + J * dt);
    // Steering: pure pursuit of the path shifted by the initial lateral offset, within the
    // steering and steering-rate limits; the pose follows the bicycle model (vehicle.h).
    const Projection pr = Project(path, {p.x, p.y});
    const double look = std::max(4.0, 1.2 * v);
    const double hd = HeadingAt(path, pr.s + look);
    const Vec2 target = Interpolate(path, pr.s + look) + offset * Vec2{-std::sin(hd), std::cos(hd)};
    const Vec2 d = target - Vec2{p.x, p.y};
    const double alpha = WrapAngle(std::atan2(d.y, d.x) - p.heading);
    const double kappa = 2.0 * std::sin(alpha) / std::max(Norm(d), 1.0);
    double steer_next = std::atan(kappa * geometry.wheelbase_m);
    steer_next = std::clamp(steer_next, steering - limits.max_steering_rate * dt,
                            steering + limits.max_steering_rate * dt);
    const double steer_at = SteeringBoundAt(limits, geometry, v_next, steering, dt);  // at the next speed
    steer_next = std::clamp(steer_next, -steer_at, steer_at);
    p.jerk = (a_next - a) / dt;
    p.steering_rate = (steer_next - steering) / dt;
    out.push_back(p);
    if (i == num_steps) break;
    const TrajectoryPoint last = p;
    p = TrajectoryPoint{};
    p.t = (i + 1) * dt;
    p.x = last.x + dt * v * std::cos(last.heading);
    p.y = last.y + dt * v * std::sin(last.heading);
    p.heading = WrapAngle(last.heading + dt * v * std::tan(steering) / geometry.wheelbase_m);
    p.v = v_next;
    p.acceleration = a_next;
    p.steering = steer_next;
    v = v_next;
    a = a_next;
    steering = steer_next;
  }
  out.back().jerk = 0.0;
  out.back().steering_rate = 0.0;
  return out;
}

bool AllFinite(const Trajectory& trajectory) {
  for (const TrajectoryPoint& p : trajectory)
    for (double v : {p.t, p.x, p.y, p.v, p.heading, p.acceleration, p.steering, p.jerk,
                     p.steering_rate})
      if (!std::isfinite(v)) return false;
  return true;
}

}  // namespace cogdrive::planner
