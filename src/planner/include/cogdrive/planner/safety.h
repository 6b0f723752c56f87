// cogdrive/planner/safety.h — independent checks of any trajectory (planned, fallback or
// logged) against a multimodal forecast and the vehicle limits, and the braking fallback.
//
// Collision model: the ego and every agent are oriented boxes (core/box.h; the agent's box at
// its forecast mean pose, the forecast's length and width); the clearance of a pair is the
// exact gap between the boxes, negative (minus the penetration depth) when they overlap. A
// trajectory is collision-free against a mode when every clearance the ego is responsible
// for (Responsibility below) is >= 0 at every point. Covariance is not used here — it
// tightens the planner's own constraints; this check is the plain geometric one.
//
// Responsibility: the at-fault rule of the closed-loop metrics (sim/metrics.h). The ego is
// not held to keep clear of
//   - any agent when the ego stands (v < stopped_speed_mps): an agent drives, walks or
//     stops into a stopped car (the metric's stopped_ego, whatever the agent's speed);
//   - a moving agent (>= moving_speed_mps) from behind: its centre more than a quarter of
//     the ego's length behind the ego's centre (a rear-end by it is the agent's fault).
// The planner's rows apply the standing excuse after the branching time; on the root only
// when the ego is already at rest, or in the planned stop (PlannerOptions::
// stop_standing_excuse), which every fallback's check matches: no other attempt plans to stop
// in an agent's way now because a standing ego would not be to blame.
// Contact (Contacts below; the planner only): an agent already overlapping the ego through a
// contact it made is excused, rows and checks, until the boxes part.
// Right of way (RightOfWay below; the planner and its checks only, the closed-loop at-fault
// metric stays without it): a vehicle that must give way to the ego, and in a mode does not,
// while it could still stop, is not kept clear of from where it starts to take the way:
//   - oncoming, turning across the ego's path (a left turn across through traffic);
//   - waiting beside the ego's path (parked, or at a side road), pulling out into it.
// The excuse lapses, cycle by cycle, once the agent can no longer stop: then the ego keeps
// clear of it (the proper response of RSS: right of way is given, not taken).
#pragma once

#include <vector>

#include "cogdrive/core/box.h"
#include "cogdrive/planner/problem.h"
#include "cogdrive/planner/vehicle.h"

namespace cogdrive::planner {

struct Responsibility {
  bool excuse_followers = true;
  bool excuse_stopped_ego = true;
  double stopped_speed_mps = 0.05;  // as sim::MetricsOptions::stopped_speed_mps
  double moving_speed_mps = 0.5;    // as sim::MetricsOptions::stationary_speed_mps
  bool excuse_yielding = true;           // the right-of-way rule (RightOfWay)
  double yield_deceleration_mps2 = 4.0;  // it can stop when v^2 / (2 b) <= its path to the ego's
                                         // strip (RSS's reasonable braking of the other car)
  double min_yielding_length_m = 3.0;    // vehicles only: shorter boxes (pedestrians, cyclists)
                                         // are always kept clear of
};

// Which modes of which agents take the ego's right of way (Responsibility above), and from
// when. Computed once per planning cycle from the forecast and the ego's corridor.
struct RightOfWay {
  int num_modes = 0;
  std::vector<double> excused_from_s;  // [agent * num_modes + mode], s after the forecast's
                                       // origin; kInf (or empty): the ego is always held
  // [agent * num_modes + mode]: 1 when the mode was waiting at the forecast's origin (a parked
  // car, a car at a side road): it gives way by staying where it stands, so the ego keeps
  // clear of its box there (Holds); an oncoming car that turns across is not checked from
  // its turn on.
  std::vector<char> waits;
  bool Excused(int agent, int mode, double t_s) const { return t_s >= ExcusedFrom(agent, mode); }
  // When mode `mode` of `agent` starts to give way (kInf: never).
  double ExcusedFrom(int agent, int mode) const {
    const size_t i = static_cast<size_t>(agent) * num_modes + mode;
    return i < excused_from_s.size() ? excused_from_s[i] : kInf;
  }
  // A waiting mode that gives way: from ExcusedFrom on it stands where it was then.
  bool Holds(int agent, int mode) const {
    const size_t i = static_cast<size_t>(agent) * num_modes + mode;
    return i < waits.size() && waits[i] && excused_from_s[i] < kInf;
  }
  // How the ego must see mode `mode` of `agent` at t_s (the planner's rows and SafetyCheck
  // both read it): `checked` false once the mode yields; else the forecast read at `at_s`,
  // which is ExcusedFrom when the mode stands where it waits (`standing`: speed 0).
  struct View {
    bool checked = true;
    double at_s = 0.0;
    bool standing = false;
  };
  // Not held to any mode of `agent` for the whole cycle (a contact the agent made,
  // Contacts below): excused from t = 0, never standing. The vectors must be sized (as
  // YieldingModes sizes them); an agent beyond them is left as it is.
  void ExcuseAgent(int agent);
  View Seen(int agent, int mode, double t_s) const {
    const double from = ExcusedFrom(agent, mode);
    if (t_s < from) return {true, t_s, false};
    if (Holds(agent, mode)) return {true, from, true};
    return {false, t_s, false};
  }
};

// Mode k of agent a is excused from the step it starts to leave its line (it has moved 0.25 m
// towards the ego's path, or turned 5 deg towards it), when at the first step t_in at which
// its box overlaps the ego's path strip (strip_half_width_m either side of `centerline`,
// map frame, the ego's lane route; the planner uses half the ego's width plus its clearance;
// lane boundaries are not used: in junctions they are virtual and widened) all hold:
//   - it is a vehicle (box length >= min_yielding_length_m) ahead of the ego along the
//     centreline and, at the first step, either
//       waiting: slower than moving_speed_mps, its centre outside the strip (a queue ahead
//       in the lane is never excused), or
//       oncoming: its box outside the strip, heading against the centreline (> 135 deg);
//   - it got there by leaving its line towards the ego: by 0.5 m, or turned by 10 deg (a
//     straight oncoming car on a path that bends across its lane, an ego turning left, is
//     never excused; nor is a parked car reaching into the lane that only rolls on);
//   - braking at yield_deceleration_mps2 from its first-step speed, it stops within its path
//     to t_in.
// Everything kInf when rule.excuse_yielding is false or the centreline has under 2 points.
RightOfWay YieldingModes(const JointForecast& forecast, const Polyline& centerline,
                         double strip_half_width_m, Vec2 ego_position, const Responsibility& rule);

// Contact between the ego and each agent at the forecast's first step (dt_s after the
// origin): the agent's box in each mode against the ego's box dead-reckoned from `ego` at
// constant speed and heading (within one step no control moves the ego more than a few cm
// from that). Below 0 clearance no trajectory keeps clear of the agent.
struct Contact {
  double clearance_m = kInf;  // smallest over the modes, m (negative: overlap)
  bool blameless = false;     // overlapping, and for every overlapping mode the ego is not
                              // responsible for it there (EgoResponsible: it came from
                              // behind, or the ego stands; or, seen first mid-contact, its
                              // centre is behind the ego's and it is faster along the
                              // ego's heading by moving_speed_mps: it drives into the ego)
  bool behind = true;         // every mode within kContactReleaseM has its centre more than
                              // a quarter of the ego's length behind the ego's centre
};
// The planner excuses an agent from a blameless contact's start until the boxes have parted
// by kContactReleaseM, or, parted by less, it is no longer behind: the at-fault call is made
// at the start, as the closed-loop metric makes it.
constexpr double kContactReleaseM = 1.0;
std::vector<Contact> Contacts(const JointForecast& forecast, const EgoState& ego,
                              const EgoGeometry& geometry, const Responsibility& rule);

// True when the ego (centre, heading as the unit vector ego_forward = (cos, sin), speed v, box
// length) must keep clear of an agent centred at agent_center moving at agent_speed_mps;
// stopped_excuse applies the stopped-ego excuse.
bool EgoResponsible(Vec2 ego_center, Vec2 ego_forward, double ego_v, double ego_length_m,
                    Vec2 agent_center, double agent_speed_mps, const Responsibility& rule,
                    bool stopped_excuse);

// The agent's box of a forecast state and its speed there (finite difference over the
// forecast's neighbouring steps), m/s.
OrientedBox ForecastBox(const AgentForecastTrack& agent, const ForecastState& s);
double ForecastSpeed(const JointForecast& f, int agent, int mode, double t_s);

struct SafetyReport {
  bool collision_free = true;
  double min_clearance_m = kInf;  // smallest box gap the ego is responsible for (kInf: none)
  int worst_agent = -1, worst_mode = -1;
  double worst_time_s = 0.0;
};

// Checks the points of `trajectory` with t in [t_begin, t_end] against the listed modes
// (all modes when `modes` is empty). The ego footprint comes from `geometry`; a mode that
// `right_of_way` excuses (when given) is not checked from the time it starts to give way,
// but a waiting one (RightOfWay::Holds) is checked as standing where it was then: a parked
// car whose forecast drifts into the lane is still kept clear of where it stands.
SafetyReport SafetyCheck(const Trajectory& trajectory, const JointForecast& forecast,
                         const EgoGeometry& geometry, const std::vector<int>& modes = {},
                         double t_begin = 0.0, double t_end = kInf,
                         const Responsibility& rule = {},
                         const RightOfWay* right_of_way = nullptr);

// The forecast's expected number of collisions of `trajectory` that the ego would be
// responsible for (the same rules and right of way as SafetyCheck): each agent's mode it
// overlaps at some point counts with the agent's own probability of that mode
// (AgentForecastTrack::Probabilities), and the earliest such overlap. A choice among
// trajectories that all fail SafetyCheck (the unverified fallback) compares these.
struct CollisionRisk {
  double expected_collisions = 0.0;  // sum of the colliding agent modes' probabilities
  double first_contact_s = kInf;     // earliest responsible overlap, s (kInf: none)
  int colliding_modes = 0;           // agent modes with an overlap
};
CollisionRisk ExpectedCollisions(const Trajectory& trajectory, const JointForecast& forecast,
                                 const EgoGeometry& geometry, const Responsibility& rule = {},
                                 const RightOfWay* right_of_way = nullptr);

struct LimitReport {
  bool within_limits = true;
  // Worst slack (limit minus value; negative = violated), per limit.
  double speed_margin = kInf;          // min(v, max_speed - v), m/s
  double acceleration_margin = kInf;   // m/s^2
  double jerk_margin = kInf;           // m/s^3
  double steering_margin = kInf;       // rad
  double steering_rate_margin = kInf;  // rad/s
  double curvature_margin = kInf;      // 1/m
  std::string first_violation;         // "jerk at t=1.30 s" or empty
};

// Every dynamic limit at every point (jerk and steering rate from the stored inputs and from
// finite differences of consecutive points, whichever is larger). tolerance absorbs rounding.
LimitReport CheckLimits(const Trajectory& trajectory, const VehicleLimits& limits,
                        const EgoGeometry& geometry, double tolerance = 1e-6);

// Maximum braking along the corridor's centreline: the ego decelerates with the jerk limit to
// max_deceleration, easing off so that it stops with zero acceleration, and steers (pure
// pursuit, within the steering and steering-rate limits) to follow the centreline shifted by
// its initial lateral offset; the poses follow the bicycle model of vehicle.h, so every
// limit holds. num_steps + 1 points at dt.
Trajectory MaxBrakingAlongPath(const EgoState& ego, const Polyline& path, int num_steps,
                               double dt, const VehicleLimits& limits, const EgoGeometry& geometry);

// True when every number of every point (time, pose, speed, inputs) is finite.
bool AllFinite(const Trajectory& trajectory);

}  // namespace cogdrive::planner
