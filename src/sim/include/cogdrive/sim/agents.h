// cogdrive/sim/agents.h — the other agents of a closed-loop run: log replay, or reactive
// agents that respond to the simulated ego (issue 15).
//
// Frames and units: the scenario's map frame, metres, seconds, m/s, m/s^2.
//
// Policies:
//   log  every agent replays its log (the ego's behaviour changes nothing).
//   idm  vehicles, buses, motorcyclists and cyclists present at the start step drive along a
//        lane path matched to their logged trajectory, longitudinally by IDM+ (Treiber's
//        min-form of the Intelligent Driver Model):
//          a = max(min(clamp(a_free, -max_decel, max_tracking_accel), a_int), -max_decel)
//          a_free = a_log(t) + k_v (v_log(t) - v) + k_s clamp(s_log(t) - s, +-catch_up_m)
//                   (the desired speed is the logged speed profile: with nothing in the way
//                   the agent re-drives its log, and after a delay it catches up gently;
//                   v_log and a_log are differences of the logged positions over +-0.3 s and
//                   +-0.2 s, as some logs leave their velocity fields at zero)
//          a_int  = max_accel (1 - (s* / gap)^2),  s* = s0 + v T + v dv / (2 sqrt(ab)),
//        the leader being the nearest of the ego and the other agents ahead on its path
//        (their box centre ahead, within w_agent / 2 + lateral_margin_m + the box's half
//        extent across the path of the path: a crossing car reaches in by half its length), gap = bumper to bumper along the path, dv = v - v_leader
//        along the path. Per-agent fit from the log: s0 and T are lowered (never raised) from
//        the defaults so that the logged gaps to logged leaders would not have made the agent
//        brake (s0 <= 0.8 min gap, s0 + v T <= 0.8 gap at every logged step); an agent its log
//        drives alongside or through (a negative gap: a cyclist filtering past cars, an
//        overtake) is never its leader.
//        Crossing rule (yield to the ego): the ego's box, extrapolated at constant velocity
//        for 0.5 .. yield_horizon_s, enters the agent's path corridor ahead at arc length s_c
//        at time tau_ego; the agent, at max(v, 1 m/s), would get there at tau_agent. If
//        tau_ego <= tau_agent + yield_margin_s the ego is first and the agent treats the
//        conflict point as a stopped leader; an ego standing across the path is a leader,
//        and so is any corner of the ego's box inside the path corridor ahead (the box's
//        centre can project beside or behind the agent on a turn while its front reaches in).
//        Agents do not yield to each other at crossings (another agent heading more than
//        60 degrees off the path is not a leader: their logs resolve who goes first), only
//        to one ahead in their path.
//        The path: the lane route from the lane its logged path starts on
//        (LaneGraph::LaneAlongPath: where junction connectors overlap, the one the log takes)
//        along the successors its logged path takes (LaneGraph::RouteAlongPath), its centreline with
//        the logged lateral offset added (interpolated by arc length), cut where the log's
//        last position projects. An agent exists over the steps its log does.
//        Pedestrians replay their log, but wait (their log time stops) while the moving ego's
//        box (v > 0.5 m/s) is within pedestrian_clearance_m of where their log takes them in
//        the next pedestrian_lookahead_s; otherwise they walk on, and never into the ego:
//        where their log would come within 0.3 m of its box they are put 0.3 m out along the
//        separating direction, as people walk around a car.
//        Agents that appear after the start step enter as logged and react from then on.
//        A vehicle with no lane within match_distance_m of its first pose, or whose logged
//        path leaves the matched lanes by more than match_distance_m (parking lots, U-turns,
//        lanes missing from the map), drives by the same IDM+ along its own logged path
//        instead (counted in on_logged_path).
//        Replayed (counted, with the reason): agents not in the log at or after the start,
//        static and unknown types, parked agents (logged speed below 0.5 m/s throughout),
//        reversing ones (their logged motion is against their heading),
//        vehicles whose logged path is shorter than 1 m, every vehicle when the scene has no
//        map.
//   sumo generated scenes only: SUMO itself drives every vehicle and person, co-simulated in
//        process through libsumo with the ego put in every step (cogdrive/sim/sumo_agents.h
//        has the rules); agents SUMO does not have at a step replay their log there.
#pragma once

#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "cogdrive/core/box.h"
#include "cogdrive/core/scenario.h"
#include "cogdrive/sim/sumo_agents.h"

namespace cogdrive {
class LaneGraph;
}

namespace cogdrive::sim {

enum class AgentPolicy { kLog, kIdm, kSumo };
const char* ToString(AgentPolicy policy);  // "log", "idm", "sumo"
// "log" | "idm" | "sumo"; throws ConfigError naming `field` otherwise.
AgentPolicy ParseAgentPolicy(const std::string& name, const std::string& field = "--agents");

// The one field list of IdmOptions: X(name, default) per field (every field a double).
#define COGDRIVE_IDM_OPTION_FIELDS(X)                                                          \
  X(max_accel_mps2, 1.5)          /* a */                                                      \
  X(comfortable_decel_mps2, 2.0)  /* b */                                                      \
  X(max_decel_mps2, 6.0)          /* hard braking limit */                                     \
  X(max_tracking_accel_mps2, 4.0) /* a_free at most (the log's own accelerations) */           \
  X(default_headway_s, 1.2)       /* T before the fit */                                       \
  X(min_headway_s, 0.3)           /* the fit's floor */                                        \
  X(default_min_gap_m, 2.0)       /* s0 before the fit */                                      \
  X(min_min_gap_m, 0.5)           /* the fit's floor */                                        \
  X(speed_gain_per_s, 1.0)        /* k_v of a_free */                                          \
  X(position_gain_per_s2, 0.3)    /* k_s of a_free */                                          \
  X(catch_up_m, 5.0)              /* the position error a_free acts on, at most */             \
  X(match_distance_m, 2.5)        /* logged positions within this of the matched path */       \
  X(lateral_margin_m, 0.3)        /* corridor of the path beyond the half widths */            \
  X(look_ahead_m, 80.0)           /* leaders farther ahead are ignored */                      \
  X(yield_horizon_s, 4.0)         /* the crossing rule's look-ahead */                         \
  X(yield_margin_s, 1.0)          /* the ego counts as first up to this much after the agent */ \
  X(pedestrian_clearance_m, 1.0)  /* pedestrians wait for a moving ego this close */           \
  X(pedestrian_lookahead_s, 1.5)  /* ... to where their log goes within this time */

struct IdmOptions {
#define COGDRIVE_IDM_FIELD(name, value) double name = value;
  COGDRIVE_IDM_OPTION_FIELDS(COGDRIVE_IDM_FIELD)
#undef COGDRIVE_IDM_FIELD
  // f(name, value) for every field, in order (the resolved config, tests).
  template <class F>
  void ForEachField(F&& f) const {
#define COGDRIVE_IDM_FIELD(name, value) f(#name, name);
    COGDRIVE_IDM_OPTION_FIELDS(COGDRIVE_IDM_FIELD)
#undef COGDRIVE_IDM_FIELD
  }
  template <class F>
  void ForEachField(F&& f) {  // the same, writable (config files)
#define COGDRIVE_IDM_FIELD(name, value) f(#name, name);
    COGDRIVE_IDM_OPTION_FIELDS(COGDRIVE_IDM_FIELD)
#undef COGDRIVE_IDM_FIELD
  }
  // False with *why naming the field when a value is out of range.
  bool IsValid(std::string* why) const;
};

struct AgentsSummary {
  std::string policy = "log";
  int reactive = 0;   // IDM agents
  int on_logged_path = 0;  // of which without a lane match, along their own logged path
  int waiting_pedestrians = 0;  // pedestrians that replay with waiting (idm)
  int replay = 0;     // replayed agents (all of them under log)
  int replayed_steps = 0;         // sumo: agent-steps replayed because SUMO did not have the agent
  double sumo_start_error_m = 0;  // sumo: largest SUMO-to-log distance at the start (SumoAgents)
  std::map<std::string, std::string> replayed_ids;  // idm: track id -> why it replays
  std::set<std::string> reactive_ids;               // IDM agents and waiting pedestrians
};

// Replayed agents per reason, from a track id -> reason map (AgentsSummary::replayed_ids).
std::map<std::string, int> ReplayReasons(const std::map<std::string, std::string>& replayed_ids);

// The simulated ego as the agents see it at a step.
struct EgoView {
  OrientedBox box;
  double vx = 0.0, vy = 0.0;  // m/s
};

class Agents {
 public:
  // Prepares the agents of `scenario` (every track but `ego_id`) for a run from start_step.
  // `graph`: the lane graph of scenario.map when the caller has one (nullptr: built here
  // when needed). Throws ConfigError for invalid options; with sumo, what SumoAgents throws.
  Agents(const Scenario& scenario, const std::string& ego_id, int start_step, AgentPolicy policy,
         const IdmOptions& options = {}, const LaneGraph* graph = nullptr, const SumoOptions& sumo = {});
  ~Agents();
  Agents(Agents&&) noexcept;
  Agents& operator=(Agents&&) noexcept;

  // Every agent's state at step t + 1 into `scene` (the run's live copy of the scenario,
  // states at steps <= t as simulated so far), given the ego at step t (nullptr: no ego,
  // e.g. to measure the agents against their logs). The ego's own track is not touched.
  // `ego_next`: the ego at t + 1 when known (sumo puts it there before SUMO's step, so that
  // SUMO's agents react to the ego at t; nullptr: `ego` is used); log and idm ignore it.
  void Step(int t, const EgoView* ego, Scenario* scene, const EgoView* ego_next = nullptr);

  // With sumo it grows during the run (the agents SUMO drove so far).
  const AgentsSummary& summary() const;
  bool IsReactive(const std::string& track_id) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cogdrive::sim
