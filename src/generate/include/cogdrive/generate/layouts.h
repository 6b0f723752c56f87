// cogdrive/generate/layouts.h — randomised road layouts built from SUMO plain XML (nodes,
// edges, connections) through netconvert, and the traffic demand driven on them.
//
// Each call draws the geometry from `rng` (arm angles, lengths, lane counts and widths,
// curvature, roundabout radius, ramp angle ...) so no two instances look alike, and writes
// into `work_dir`: layout.nod.xml, layout.edg.xml, [layout.con.xml], layout.net.xml.
// Frame: SUMO's network frame, metres. Right-hand traffic.
#pragma once

#include <cstdint>
#include <optional>
#include <random>
#include <string>
#include <vector>

namespace cogdrive::generate {

enum class LayoutKind {
  kFourWayPriority,   // unsignalised 4-way, major road has right of way
  kFourWayRightBeforeLeft,
  kTPriority,         // unsignalised T junction, the through road has right of way
  kTRightBeforeLeft,
  kSignalised,        // 4-way with a fixed-time traffic light
  kRoundabout,
  kHighwayMerge,      // on-ramp with an acceleration lane that ends
  kMultiLane,         // 2-4 lane road with a lane drop: lane changes and cut-ins
};
inline constexpr int kNumLayoutKinds = 8;
const char* ToString(LayoutKind kind);  // "four_way_priority", ... (the --layouts spelling)
std::optional<LayoutKind> ParseLayoutKind(const std::string& name);
std::vector<LayoutKind> AllLayoutKinds();

// Deterministic random numbers (no std:: distributions: their output differs across
// standard libraries, and shards must be byte-identical for a seed).
class Rng {
 public:
  explicit Rng(uint64_t seed) : engine_(seed) {}
  double Uniform(double lo, double hi);  // [lo, hi)
  int UniformInt(int lo, int hi);        // [lo, hi]
  bool Bernoulli(double p);
  double Exponential(double rate);       // mean 1 / rate
  double Normal(double mean, double sd);
  uint64_t Next() { return engine_(); }

 private:
  std::mt19937_64 engine_;
};

struct Route {
  std::vector<std::string> edges;
  double weight = 1.0;       // relative demand
  bool bicycles = false;     // cyclists may take it (urban layouts)
};

// A pedestrian trip: from the sidewalk of edge `from` (starting near its junction end) to the
// sidewalk of edge `to` (arriving 10-30 m after its start); SUMO's pedestrian router takes the
// walking areas and crossings in between.
struct Walk {
  std::string from, to;
};

struct Network {
  LayoutKind kind;
  std::string net_path;      // netconvert's output
  std::vector<Route> routes;
  double flow_veh_per_h = 800;  // total demand drawn for this instance
  // Junction layouts: sidewalks, walking areas and zebra crossings on every arm
  // (netconvert --sidewalks.guess --crossings.guess --walkingareas) and pedestrian demand.
  bool crossings = false;
  std::vector<Walk> walks;
  double flow_ped_per_h = 0;    // persons per hour over all walks
  std::string description;      // e.g. "4 arms, 2/1 lanes, 3.3 m"
};

// Writes plain XML and runs netconvert (throws cogdrive::Error when it fails or is missing).
Network BuildNetwork(LayoutKind kind, Rng& rng, const std::string& work_dir,
                     const std::string& netconvert_binary = "netconvert");

// Rare behaviours a driver may be given (cogdrive generate --rare-share). The first four are
// drawn uniformly for rare_driver_share of the drivers; kIgnoreRightOfWay ("ignores right of
// way fully": foes, red lights and keep-clear) only for ignore_right_of_way_share of them,
// which cogdrive generate --collision-share sets to provoke collisions.
enum class RareBehaviour {
  kNone,
  kForceRightOfWay,
  kLateYield,
  kHardBraking,
  kAggressiveCutIn,
  kIgnoreRightOfWay
};
inline constexpr int kNumRareBehaviours = 6;
const char* ToString(RareBehaviour b);  // "none", "force_right_of_way", ...

// Distributions of SUMO driver-model parameters (Krauss car following, LC2013 lane changing,
// junction model). Ranges are uniform [lo, hi] unless noted.
struct DriverPopulation {
  double speed_factor_mean = 1.0, speed_factor_sd = 0.1;  // x speed limit; normal, clipped
  double sigma_lo = 0.2, sigma_hi = 0.6;                  // driver imperfection (0..1)
  double tau_lo = 0.8, tau_hi = 1.6;                      // desired time headway, s
  double min_gap_lo = 1.5, min_gap_hi = 3.0;              // standstill gap, m
  double accel_lo = 2.0, accel_hi = 3.2;                  // m/s^2
  double decel_lo = 3.5, decel_hi = 5.0;                  // comfortable braking, m/s^2
  double impatience_lo = 0.0, impatience_hi = 0.5;
  double jm_sigma_minor_lo = 0.0, jm_sigma_minor_hi = 0.5;
  double lc_assertive_lo = 0.8, lc_assertive_hi = 1.5;
  double bicycle_share = 0.06;  // of departures on routes that allow bicycles
  // Share of drivers given one of the rare behaviours (uniformly chosen among the four).
  double rare_driver_share = 0.1;
  // Share of drivers who ignore right of way fully (kIgnoreRightOfWay); 0 = none.
  double ignore_right_of_way_share = 0.0;
  // Pedestrians (layouts with crossings): speed factor x SUMO's 1.39 m/s, normal, clipped
  // to [0.6, 1.4]; departure 5-30 m before the junction end of the first sidewalk.
  double ped_speed_factor_mean = 1.0, ped_speed_factor_sd = 0.12;
};

struct Agent {
  std::string id;         // SUMO vehicle or person id
  bool bicycle = false;
  bool pedestrian = false;  // a SUMO person (walking)
  double length_m = 4.5, width_m = 1.8;
  RareBehaviour rare = RareBehaviour::kNone;
};

// Writes a SUMO route file (one vType per agent; vehicles and persons sorted by departure)
// covering [0, end_s) and returns the agents in order of departure.
std::vector<Agent> WriteDemand(const Network& net, const DriverPopulation& population, double end_s,
                               Rng& rng, const std::string& route_path);

}  // namespace cogdrive::generate
