#include "cogdrive/sim/agents.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <unordered_set>

#include "cogdrive/core/error.h"
#include "cogdrive/map/lane_graph.h"
#include "cogdrive/map/polyline.h"
#include "cogdrive/sim/metrics.h"  // AgentBox

namespace cogdrive::sim {

const char* ToString(AgentPolicy policy) {
  return policy == AgentPolicy::kIdm ? "idm" : policy == AgentPolicy::kSumo ? "sumo" : "log";
}

AgentPolicy ParseAgentPolicy(const std::string& name, const std::string& field) {
  if (name == "log") return AgentPolicy::kLog;
  if (name == "idm") return AgentPolicy::kIdm;
  if (name == "sumo") return AgentPolicy::kSumo;
  throw ConfigError(field, "unknown agent policy '" + name + "' (known: log, idm, sumo)");
}

bool IdmOptions::IsValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  auto positive = [](double x) { return std::isfinite(x) && x > 0; };
  if (!positive(max_accel_mps2)) return fail("max_accel_mps2: expected > 0");
  if (!positive(comfortable_decel_mps2)) return fail("comfortable_decel_mps2: expected > 0");
  if (!positive(max_decel_mps2)) return fail("max_decel_mps2: expected > 0");
  if (!positive(max_tracking_accel_mps2)) return fail("max_tracking_accel_mps2: expected > 0");
  if (!positive(min_headway_s) || !(default_headway_s >= min_headway_s))
    return fail("default_headway_s / min_headway_s: expected 0 < min <= default");
  if (!positive(min_min_gap_m) || !(default_min_gap_m >= min_min_gap_m))
    return fail("default_min_gap_m / min_min_gap_m: expected 0 < min <= default");
  if (!(speed_gain_per_s >= 0) || !(position_gain_per_s2 >= 0) || !(catch_up_m >= 0))
    return fail("speed_gain_per_s / position_gain_per_s2 / catch_up_m: expected >= 0");
  if (!positive(match_distance_m)) return fail("match_distance_m: expected > 0");
  if (!(lateral_margin_m >= 0)) return fail("lateral_margin_m: expected >= 0");
  if (!positive(look_ahead_m)) return fail("look_ahead_m: expected > 0");
  if (!(yield_horizon_s >= 0) || !(yield_margin_s >= 0)) return fail("yield_horizon_s / yield_margin_s: expected >= 0");
  if (!(pedestrian_clearance_m >= 0) || !(pedestrian_lookahead_s >= 0))
    return fail("pedestrian_clearance_m / pedestrian_lookahead_s: expected >= 0");
  return true;
}

namespace {

bool DrivesOnLanes(ObjectType type) { return IsVehicleLike(type) || type == ObjectType::kCyclist; }

// Half of a box's extent along (or, with across, across) a direction at angle dh to its heading.
double HalfExtent(const OrientedBox& box, double dh, bool across = false) {
  const double c = std::abs(std::cos(dh)), s = std::abs(std::sin(dh));
  return 0.5 * (across ? box.length_m * s + box.width_m * c : box.length_m * c + box.width_m * s);
}

// Linear interpolation of y(x) over increasing xs, held at the ends.
double InterpolateBy(const std::vector<double>& xs, const std::vector<double>& ys, double x) {
  if (xs.empty()) return 0.0;
  if (x <= xs.front()) return ys.front();
  if (x >= xs.back()) return ys.back();
  const size_t i = std::upper_bound(xs.begin(), xs.end(), x) - xs.begin();
  const double w = (x - xs[i - 1]) / (xs[i] - xs[i - 1]);
  return ys[i - 1] + w * (ys[i] - ys[i - 1]);
}

// A reactive vehicle on its lane path.
struct Vehicle {
  int track = 0;
  int first = 0, last = 0;             // steps of its log (first = the run's start step)
  Polyline path;                       // matched lane centreline (map frame)
  double path_length = 0.0;
  std::vector<double> offset_s, offset_d;  // logged lateral offset by arc length
  std::vector<double> s_log, v_log, a_log;  // per step first .. last
  double s = 0.0, v = 0.0;             // current arc length and speed
  double headway_s = 1.2, min_gap_m = 2.0;
  std::unordered_set<int> passes;      // tracks its log drives alongside or through: no leaders
  double length = 4.5, width = 2.0;

  double Offset(double at) const { return InterpolateBy(offset_s, offset_d, at); }
  Vec2 PositionAt(double at) const {
    const Vec2 c = Interpolate(path, at);
    const double h = HeadingAt(path, at);
    const double d = Offset(at);
    return {c.x - std::sin(h) * d, c.y + std::cos(h) * d};
  }
};

struct Pedestrian {
  int track = 0;
  double log_step = 0.0;  // the log time it is at (stops while waiting)
  int first = 0, last = 0;
};

// Something an agent may have to follow: its box and velocity at the current step.
struct Obstacle {
  OrientedBox box;
  double vx = 0.0, vy = 0.0;
  int track = -1;  // -1 = the ego
};

}  // namespace

struct Agents::Impl {
  const Scenario* scenario = nullptr;
  std::string ego_id;
  AgentPolicy policy = AgentPolicy::kLog;
  IdmOptions options;
  AgentsSummary summary;
  std::vector<Vehicle> vehicles;
  std::vector<Pedestrian> pedestrians;
  std::vector<int> replayed;  // track indices
  std::unique_ptr<SumoAgents> sumo;  // policy sumo: SUMO drives the agents

  void Replay(int track, const std::string& reason) {
    replayed.push_back(track);
    ++summary.replay;
    if (!reason.empty()) summary.replayed_ids[scenario->tracks[track].id] = reason;
  }

  // Nearest obstacle ahead on v's path: (gap bumper to bumper, its speed along the path).
  struct Lead {
    double gap = std::numeric_limits<double>::infinity();
    double speed = 0.0;
  };

  // A box in veh's path corridor ahead of arc length s_from (its extent across the path
  // included: a crossing car reaches in by half its length).
  struct OnPath {
    double s = 0.0;          // arc length of its centre's projection
    double heading = 0.0;    // the path's heading there
    double gap = 0.0;        // bumper to bumper along the path, from veh at s_from
    bool crossing = false;   // heading more than 60 degrees off the path
  };
  std::optional<OnPath> AlongPath(const Vehicle& veh, double s_from, const OrientedBox& box) const {
    const Projection proj = Project(veh.path, box.center);
    if (proj.s <= s_from || proj.s - s_from > options.look_ahead_m) return std::nullopt;
    if (proj.s >= veh.path_length - 1e-6 && proj.distance > std::abs(proj.lateral) + 0.5) return std::nullopt;
    OnPath on;
    on.s = proj.s;
    on.heading = HeadingAt(veh.path, proj.s);
    const double dh = box.heading - on.heading;
    if (std::abs(proj.lateral - veh.Offset(proj.s)) >
        0.5 * veh.width + HalfExtent(box, dh, /*across=*/true) + options.lateral_margin_m)
      return std::nullopt;
    on.gap = proj.s - s_from - 0.5 * veh.length - HalfExtent(box, dh);
    on.crossing = std::abs(std::cos(dh)) < 0.5;
    return on;
  }

  Lead FindLead(const Vehicle& veh, const std::vector<Obstacle>& obstacles, const EgoView* ego) const {
    Lead lead;
    const Vec2 here = veh.PositionAt(veh.s);
    for (const Obstacle& o : obstacles) {
      if (o.track == veh.track || veh.passes.count(o.track)) continue;
      if (Distance(o.box.center, here) > options.look_ahead_m + 15.0) continue;
      const auto on = AlongPath(veh, veh.s, o.box);
      // Another agent crossing the path: their logs resolve who goes first (only the ego,
      // whom the logs do not know, is yielded to across the path).
      if (!on || (o.track >= 0 && on->crossing)) continue;
      if (on->gap < lead.gap) {
        lead.gap = on->gap;
        lead.speed = std::max(0.0, o.vx * std::cos(on->heading) + o.vy * std::sin(on->heading));
      }
    }
    // The ego reaching into the path ahead with a corner while its centre lies beside or
    // behind (a turning agent sweeping past the ego's front): that corner is a stopped leader.
    if (ego) {
      for (const Vec2& c : ego->box.Corners()) {
        const Projection pc = Project(veh.path, c);
        if (pc.s <= veh.s || pc.s - veh.s > options.look_ahead_m) continue;
        if (pc.s >= veh.path_length - 1e-6) continue;
        if (std::abs(pc.lateral - veh.Offset(pc.s)) > 0.5 * veh.width + options.lateral_margin_m) continue;
        const double gap = pc.s - veh.s - 0.5 * veh.length;
        if (gap < lead.gap) {
          lead.gap = gap;
          lead.speed = 0.0;
        }
      }
    }
    // Crossing rule: the ego extrapolated at constant velocity enters the path ahead first.
    if (ego && options.yield_horizon_s > 0) {
      const Projection now = Project(veh.path, ego->box.center);
      const bool follower = now.s <= veh.s &&
                            std::abs(now.lateral - veh.Offset(now.s)) <= 0.5 * (veh.width + ego->box.width_m) + 1.0;
      if (!follower) {
        for (double tau = 0.5; tau <= options.yield_horizon_s + 1e-9; tau += 0.5) {
          OrientedBox future = ego->box;
          future.center = future.center + tau * Vec2{ego->vx, ego->vy};
          const auto on = AlongPath(veh, veh.s, future);
          if (!on) continue;
          // Same direction: a leader or a follower, not a crossing.
          if (std::abs(WrapAngle(ego->box.heading - on->heading)) < 0.5) continue;
          const double tau_agent = std::max(on->gap, 0.0) / std::max(veh.v, 1.0);
          if (tau <= tau_agent + options.yield_margin_s && on->gap < lead.gap) {
            lead.gap = on->gap;
            lead.speed = 0.0;
          }
          break;  // the first entry into the corridor decides
        }
      }
    }
    return lead;
  }

  void Fit(Vehicle* veh) const {
    const Scenario& s = *scenario;
    double min_gap = std::numeric_limits<double>::infinity();
    std::vector<std::pair<double, double>> gap_speed;
    for (int k = veh->first; k <= veh->last; ++k) {
      const AgentState& me = s.tracks[veh->track].states[k];
      if (!me.valid) continue;
      const double s_at = veh->s_log[k - veh->first];
      double best = std::numeric_limits<double>::infinity();
      for (size_t j = 0; j < s.tracks.size(); ++j) {
        // The ego's logged track is not there in a run (the simulated ego is).
        if (static_cast<int>(j) == veh->track || s.tracks[j].id == ego_id || !s.tracks[j].ValidAt(k)) continue;
        const AgentState& o = s.tracks[j].states[k];
        if (Distance(o.position(), me.position()) > options.look_ahead_m) continue;
        const auto on = AlongPath(*veh, s_at, AgentBox(s.tracks[j], o));
        if (!on || on->crossing) continue;  // crossing: never a leader (FindLead)
        if (on->gap < 0.0) {
          veh->passes.insert(static_cast<int>(j));  // side by side in the log (filtering, overtaking)
          continue;
        }
        if (!veh->passes.count(static_cast<int>(j))) best = std::min(best, on->gap);
      }
      if (std::isfinite(best)) {
        min_gap = std::min(min_gap, best);
        gap_speed.push_back({best, veh->v_log[k - veh->first]});
      }
    }
    veh->min_gap_m = options.default_min_gap_m;
    if (std::isfinite(min_gap)) veh->min_gap_m = std::clamp(0.8 * min_gap, options.min_min_gap_m, options.default_min_gap_m);
    veh->headway_s = options.default_headway_s;
    for (const auto& [gap, v] : gap_speed)
      if (v > 1.0) veh->headway_s = std::min(veh->headway_s, (0.8 * gap - veh->min_gap_m) / v);
    veh->headway_s = std::max(veh->headway_s, options.min_headway_s);
  }

  // The agent's own logged path (no lanes) as its path; false when it is too short.
  bool FollowLog(Vehicle* veh) const {
    const Track& t = scenario->tracks[veh->track];
    veh->path.clear();
    for (int k = veh->first; k <= veh->last; ++k)
      if (t.states[k].valid && (veh->path.empty() || Distance(veh->path.back(), t.states[k].position()) > 0.2))
        veh->path.push_back(t.states[k].position());
    if (veh->path.size() < 2 || Length(veh->path) < 1.0) return false;
    // Extend straight ahead so that the front end is well defined.
    const double h = HeadingAt(veh->path, Length(veh->path));
    veh->path.push_back(veh->path.back() + Vec2{5.0 * std::cos(h), 5.0 * std::sin(h)});
    veh->offset_s.clear(), veh->offset_d.clear(), veh->s_log.clear(), veh->v_log.clear(), veh->a_log.clear();
    return BuildProfile(veh);
  }

  // The lane path of a track from the start step, or the reason it has none.
  std::optional<std::string> Match(const LaneGraph& graph, Vehicle* veh) const {
    const Track& t = scenario->tracks[veh->track];
    Polyline logged;
    double logged_length = 0.0;
    for (int k = veh->first; k <= veh->last; ++k)
      if (t.states[k].valid) {
        if (!logged.empty()) logged_length += Distance(logged.back(), t.states[k].position());
        logged.push_back(t.states[k].position());
      }
    const AgentState& s0 = t.states[veh->first];
    const auto lane = graph.LaneAlongPath(s0.position(), options.match_distance_m, s0.heading, logged);
    if (!lane || std::abs(lane->heading_error) > 1.0) return std::string("no lane within match distance");
    const auto route = logged.size() >= 2 ? graph.RouteAlongPath(lane->lane_id, logged, logged_length + 30.0, lane->s)
                                          : graph.RouteAlongSuccessors(lane->lane_id, logged_length + 30.0, lane->s);
    veh->path = graph.RouteCenterline(route);
    if (veh->path.size() < 2) return std::string("no lane within match distance");
    if (!BuildProfile(veh)) return std::string("logged path leaves its lanes");
    return std::nullopt;
  }

  // The log along veh->path: arc length (monotone), lateral offset, speed and acceleration
  // per step; the path cut a little beyond the log's end. False when the log leaves the path.
  bool BuildProfile(Vehicle* veh) const {
    const Track& t = scenario->tracks[veh->track];
    // The log along the path: arc length (monotone), lateral offset; each point projected
    // near the previous one.
    double s_prev = -std::numeric_limits<double>::infinity();
    for (int k = veh->first; k <= veh->last; ++k) {
      const AgentState& st = t.states[k];
      double s_k = s_prev, d_k = veh->offset_d.empty() ? 0.0 : veh->offset_d.back();
      if (st.valid) {
        const Projection p = std::isfinite(s_prev)
                                 ? ProjectWithin(veh->path, st.position(), s_prev - 2.0, s_prev + 15.0)
                                 : Project(veh->path, st.position());
        if (p.distance > options.match_distance_m && std::abs(p.lateral) > options.match_distance_m)
          return false;
        s_k = std::max(s_prev, p.s);
        d_k = p.lateral;
        if (veh->offset_s.empty() || s_k > veh->offset_s.back() + 0.05) {
          veh->offset_s.push_back(s_k);
          veh->offset_d.push_back(d_k);
        }
      }
      if (!std::isfinite(s_k)) s_k = 0.0;
      veh->s_log.push_back(s_k);
      s_prev = s_k;
    }
    // Speed from the logged positions (central differences over +-3 steps): the datasets'
    // velocity fields are not always filled (AV2 tracks with vx = vy = 0 while moving).
    const int n = static_cast<int>(veh->s_log.size());
    for (int i = 0; i < n; ++i) {
      const int lo = std::max(0, i - 3), hi = std::min(n - 1, i + 3);
      veh->v_log.push_back(hi > lo ? (veh->s_log[hi] - veh->s_log[lo]) / ((hi - lo) * scenario->dt_s) : 0.0);
    }
    veh->path_length = Length(veh->path);
    // Cut the path a little beyond where the log ends.
    const double end_s = std::min(veh->path_length, veh->s_log.back() + 5.0);
    Polyline cut;
    const std::vector<double> cum = CumulativeLength(veh->path);
    for (size_t i = 0; i < veh->path.size() && cum[i] < end_s; ++i) cut.push_back(veh->path[i]);
    cut.push_back(Interpolate(veh->path, end_s));
    if (cut.size() >= 2 && Length(cut) > 0.5) veh->path = cut, veh->path_length = Length(cut);
    for (size_t i = 0; i < veh->v_log.size(); ++i) {
      const size_t j = std::min(i + 2, veh->v_log.size() - 1), h = i > 1 ? i - 2 : 0;
      veh->a_log.push_back(j > h ? (veh->v_log[j] - veh->v_log[h]) / ((j - h) * scenario->dt_s) : 0.0);
    }
    veh->s = veh->s_log.front();
    veh->v = veh->v_log.front();
    return true;
  }
};

std::map<std::string, int> ReplayReasons(const std::map<std::string, std::string>& replayed_ids) {
  std::map<std::string, int> counts;
  for (const auto& [id, reason] : replayed_ids) ++counts[reason];
  return counts;
}

Agents::Agents(const Scenario& scenario, const std::string& ego_id, int start_step, AgentPolicy policy,
               const IdmOptions& options, const LaneGraph* lane_graph, const SumoOptions& sumo)
    : impl_(std::make_unique<Impl>()) {
  std::string why;
  if (!options.IsValid(&why)) throw ConfigError("idm." + why.substr(0, why.find(':')), why.substr(why.find(':') + 2));
  Impl& m = *impl_;
  m.scenario = &scenario;
  m.ego_id = ego_id;
  m.policy = policy;
  m.options = options;
  m.summary.policy = ToString(policy);
  if (policy == AgentPolicy::kSumo) {
    m.sumo = std::make_unique<SumoAgents>(scenario, ego_id, start_step, sumo);
    m.sumo->Summarise(&m.summary);
    return;
  }
  std::unique_ptr<LaneGraph> own_graph;
  if (policy == AgentPolicy::kIdm && scenario.map && !lane_graph) own_graph = std::make_unique<LaneGraph>(scenario.map);
  const LaneGraph* graph = scenario.map ? (lane_graph ? lane_graph : own_graph.get()) : nullptr;
  for (size_t i = 0; i < scenario.tracks.size(); ++i) {
    const Track& t = scenario.tracks[i];
    if (t.id == ego_id) continue;
    const int idx = static_cast<int>(i);
    if (policy == AgentPolicy::kLog) {
      m.Replay(idx, "");
      continue;
    }
    // Agents that appear later join where they appear.
    int first = start_step;
    while (first < static_cast<int>(t.states.size()) && !t.states[first].valid) ++first;
    const int last = t.LastValid();
    if (first >= static_cast<int>(t.states.size()) || last < first) {
      m.Replay(idx, "not in the log after the start");
      continue;
    }
    if (t.type == ObjectType::kPedestrian) {
      m.pedestrians.push_back({idx, static_cast<double>(first), first, last});
      ++m.summary.waiting_pedestrians;
      m.summary.reactive_ids.insert(t.id);
      continue;
    }
    if (!DrivesOnLanes(t.type)) {
      m.Replay(idx, "static or unknown type");
      continue;
    }
    if (!graph) {
      m.Replay(idx, "no map");
      continue;
    }
    // Parked: the log moves less than 0.5 m/s on average over every second (positions, not the
    // velocity fields, which some logs leave at zero).
    double max_speed = 0.0;
    const int second = std::max(1, static_cast<int>(std::lround(1.0 / scenario.dt_s)));
    for (int k = first; k + second <= last; ++k)
      if (t.states[k].valid && t.states[k + second].valid)
        max_speed = std::max(max_speed, Distance(t.states[k].position(), t.states[k + second].position()) /
                                             (second * scenario.dt_s));
    if (max_speed < 0.5) {
      m.Replay(idx, "parked");
      continue;
    }
    double forward = 0.0;  // logged displacement along the logged heading
    for (int k = first; k < last; ++k)
      if (t.states[k].valid && t.states[k + 1].valid)
        forward += Dot(t.states[k + 1].position() - t.states[k].position(),
                       Vec2{std::cos(t.states[k].heading), std::sin(t.states[k].heading)});
    if (forward < 0.0) {
      m.Replay(idx, "reversing");
      continue;
    }
    Vehicle veh;
    veh.track = idx;
    veh.first = first;
    veh.last = last;
    const BoxSize size = AgentBoxSize(t);
    veh.length = size.length_m;
    veh.width = size.width_m;
    if (auto reason = m.Match(*graph, &veh)) {
      // No lane path: the agent drives along its own logged path instead (still reactive).
      Vehicle own = veh;
      if (!m.FollowLog(&own)) {
        m.Replay(idx, *reason);
        continue;
      }
      veh = std::move(own);
      ++m.summary.on_logged_path;
    }
    m.Fit(&veh);
    m.vehicles.push_back(std::move(veh));
    ++m.summary.reactive;
    m.summary.reactive_ids.insert(t.id);
  }
}

Agents::~Agents() = default;
Agents::Agents(Agents&&) noexcept = default;
Agents& Agents::operator=(Agents&&) noexcept = default;

const AgentsSummary& Agents::summary() const { return impl_->summary; }
bool Agents::IsReactive(const std::string& id) const { return impl_->summary.reactive_ids.count(id) > 0; }

void Agents::Step(int t, const EgoView* ego, Scenario* scene, const EgoView* ego_next) {
  Impl& m = *impl_;
  if (m.sumo) {
    m.sumo->Step(t, ego_next ? ego_next : ego, scene);
    m.sumo->Summarise(&m.summary);
    return;
  }
  const Scenario& log = *m.scenario;
  const double dt = log.dt_s;
  auto set = [&](int track, int step, const AgentState& st) {
    Track& tr = scene->tracks[track];
    if (step < static_cast<int>(tr.states.size())) tr.states[step] = st;
  };
  for (int idx : m.replayed)
    if (t + 1 < static_cast<int>(log.tracks[idx].states.size())) set(idx, t + 1, log.tracks[idx].states[t + 1]);
  if (m.vehicles.empty() && m.pedestrians.empty()) return;

  // Everyone's box at step t, as simulated so far.
  std::vector<Obstacle> obstacles;
  if (ego) obstacles.push_back({ego->box, ego->vx, ego->vy, -1});
  for (size_t i = 0; i < scene->tracks.size(); ++i) {
    const Track& tr = scene->tracks[i];
    if (tr.id == m.ego_id || !tr.ValidAt(t)) continue;
    const AgentState& st = tr.states[t];
    obstacles.push_back({AgentBox(tr, st), st.vx, st.vy, static_cast<int>(i)});
  }

  const IdmOptions& o = m.options;
  for (Vehicle& veh : m.vehicles) {
    if (t + 1 > veh.last || t + 1 <= veh.first) {  // not yet there (then its logged entry), or gone
      set(veh.track, t + 1, t + 1 <= veh.last ? log.tracks[veh.track].states[t + 1] : AgentState{});
      continue;
    }
    const int k = std::clamp(t - veh.first, 0, static_cast<int>(veh.s_log.size()) - 1);
    const double a_free = veh.a_log[k] + o.speed_gain_per_s * (veh.v_log[k] - veh.v) +
                          o.position_gain_per_s2 * std::clamp(veh.s_log[k] - veh.s, -o.catch_up_m, o.catch_up_m);
    double a = std::clamp(a_free, -o.max_decel_mps2, o.max_tracking_accel_mps2);
    const Impl::Lead lead = m.FindLead(veh, obstacles, ego);
    if (std::isfinite(lead.gap)) {
      const double dv = veh.v - lead.speed;
      const double s_star = veh.min_gap_m + std::max(0.0, veh.v * veh.headway_s +
                                                              veh.v * dv / (2.0 * std::sqrt(o.max_accel_mps2 * o.comfortable_decel_mps2)));
      const double ratio = s_star / std::max(lead.gap, 0.1);
      a = std::min(a, o.max_accel_mps2 * (1.0 - ratio * ratio));
    }
    a = std::max(a, -o.max_decel_mps2);
    const double v_next = std::max(0.0, veh.v + a * dt);
    veh.s = std::min(veh.path_length, veh.s + 0.5 * (veh.v + v_next) * dt);
    veh.v = veh.s >= veh.path_length ? 0.0 : v_next;
    AgentState st;
    st.valid = true;
    const Vec2 p = veh.PositionAt(veh.s);
    st.x = p.x;
    st.y = p.y;
    st.heading = HeadingAt(veh.path, veh.s);
    st.vx = veh.v * std::cos(st.heading);
    st.vy = veh.v * std::sin(st.heading);
    set(veh.track, t + 1, st);
  }

  const int lookahead = static_cast<int>(std::lround(o.pedestrian_lookahead_s / dt));
  const bool ego_moving = ego && std::hypot(ego->vx, ego->vy) > 0.5;
  for (Pedestrian& ped : m.pedestrians) {
    const Track& tr = log.tracks[ped.track];
    if (t + 1 <= ped.first) {
      set(ped.track, t + 1, tr.states[t + 1]);
      continue;
    }
    const int now = static_cast<int>(std::lround(ped.log_step));
    // Wait for a moving ego near where the log goes next.
    bool wait = false;
    if (ego_moving)
      for (int k = now + 1; k <= std::min(now + lookahead, ped.last) && !wait; ++k)
        if (tr.states[k].valid) wait = BoxDistance(ego->box, AgentBox(tr, tr.states[k])) < o.pedestrian_clearance_m;
    if (!wait) ped.log_step += 1.0;
    const int k = static_cast<int>(std::lround(ped.log_step));
    AgentState st;
    if (k <= ped.last && tr.ValidAt(k)) {
      st = tr.states[k];
      if (wait) st.vx = st.vy = 0.0;
    } else if (k <= ped.last && scene->tracks[ped.track].ValidAt(t)) {
      st = scene->tracks[ped.track].states[t];  // a gap in its log: hold
    }
    // Never into the ego: where the log would come within 0.3 m of its box, the pedestrian is
    // put 0.3 m out along the separating direction (it walks around the car; each step
    // starts again from its log, so the offset is only as large as the log's intrusion).
    if (st.valid && ego) {
      const BoxSeparation sep = SeparateBoxes(AgentBox(tr, st), ego->box);
      constexpr double kKeep = 0.3;
      if (sep.distance < kKeep) {
        const Vec2 p = st.position() + (kKeep - sep.distance) * sep.normal;
        st.x = p.x;
        st.y = p.y;
      }
    }
    set(ped.track, t + 1, st);
  }
}

}  // namespace cogdrive::sim
