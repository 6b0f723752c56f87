#include "cogdrive/generate/layouts.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "cogdrive/core/error.h"
#include "cogdrive/core/geometry.h"
#include "cogdrive/generate/sumo_run.h"

namespace cogdrive::generate {

namespace {

constexpr const char* kLayoutNames[kNumLayoutKinds] = {
    "four_way_priority", "four_way_rbl", "t_priority", "t_rbl",
    "signalised",        "roundabout",   "highway_merge", "multi_lane"};
constexpr const char* kRareNames[kNumRareBehaviours] = {
    "none", "force_right_of_way", "late_yield", "hard_braking", "aggressive_cut_in", "ignore_right_of_way"};
constexpr int kNumDrawnRare = 4;  // rare_driver_share draws among the first four

// Work files are scratch (removed after the task): plain writes, no fsync.
void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  if (!out.flush()) throw Error(path + ": cannot write");
}

std::string F(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f", v);
  return buf;
}

std::string Shape(const Polyline& line) {
  std::string s;
  for (Vec2 p : line) s += (s.empty() ? "" : " ") + F(p.x) + "," + F(p.y);
  return s;
}

// Plain-XML writer state for one network.
struct PlainXml {
  std::ostringstream nodes, edges, connections;
  void Node(const std::string& id, Vec2 p, const std::string& type) {
    nodes << "  <node id=\"" << id << "\" x=\"" << F(p.x) << "\" y=\"" << F(p.y) << "\" type=\"" << type
          << "\"/>\n";
  }
  void Edge(const std::string& id, const std::string& from, const std::string& to, int lanes,
            double speed, int priority, double width, const Polyline& shape = {}) {
    edges << "  <edge id=\"" << id << "\" from=\"" << from << "\" to=\"" << to << "\" numLanes=\"" << lanes
          << "\" speed=\"" << F(speed) << "\" priority=\"" << priority << "\" width=\"" << F(width) << "\"";
    if (!shape.empty()) edges << " shape=\"" << Shape(shape) << "\"";
    edges << "/>\n";
  }
  void Connection(const std::string& from, const std::string& to, int from_lane, int to_lane) {
    connections << "  <connection from=\"" << from << "\" to=\"" << to << "\" fromLane=\"" << from_lane
                << "\" toLane=\"" << to_lane << "\"/>\n";
  }
};

// A gently curved polyline from a to b: the midpoint displaced sideways by `bow` metres.
Polyline Bowed(Vec2 a, Vec2 b, double bow, int n = 9) {
  const Vec2 d = b - a;
  const double len = Norm(d);
  const Vec2 normal{-d.y / len, d.x / len};
  Polyline line;
  for (int i = 0; i < n; ++i) {
    const double u = static_cast<double>(i) / (n - 1);
    line.push_back(a + u * d + (4.0 * u * (1.0 - u) * bow) * normal);
  }
  return line;
}

Polyline ReversedLine(Polyline line) {
  std::reverse(line.begin(), line.end());
  return line;
}

Vec2 Polar(double r, double angle) { return {r * std::cos(angle), r * std::sin(angle)}; }

// 4-way / T junctions: arms at jittered angles around a centre node of the given type.
void BuildStar(LayoutKind kind, Rng& rng, PlainXml& xml, Network& net) {
  const bool four = kind == LayoutKind::kFourWayPriority || kind == LayoutKind::kFourWayRightBeforeLeft ||
                    kind == LayoutKind::kSignalised;
  const std::string type = kind == LayoutKind::kSignalised ? "traffic_light"
                           : (kind == LayoutKind::kFourWayRightBeforeLeft || kind == LayoutKind::kTRightBeforeLeft)
                               ? "right_before_left"
                               : "priority";
  const double rotation = rng.Uniform(0, 2 * kPi);
  std::vector<double> base = four ? std::vector<double>{0, 90, 180, 270} : std::vector<double>{0, 180, 270};
  const int major_lanes = rng.UniformInt(1, 2), minor_lanes = 1;
  const double width = rng.Uniform(3.0, 3.6);
  const double major_speed = rng.Uniform(11.1, 15.3), minor_speed = rng.Uniform(8.3, 12.5);
  xml.Node("C", {0, 0}, type);
  const int n = static_cast<int>(base.size());
  for (int i = 0; i < n; ++i) {
    const double angle = rotation + (base[i] + rng.Uniform(-15, 15)) * kPi / 180.0;
    const double length = rng.Uniform(110, 170);
    const double bow = rng.Uniform(-6, 6);
    const std::string a = "A" + std::to_string(i);
    const bool major = base[i] == 0 || base[i] == 180;
    xml.Node(a, Polar(length, angle), "dead_end");
    const Polyline in = Bowed(Polar(length, angle), {0, 0}, bow);
    const int lanes = major ? major_lanes : minor_lanes;
    const double speed = major ? major_speed : minor_speed;
    xml.Edge(a + "_C", a, "C", lanes, speed, major ? 3 : 1, width, in);
    xml.Edge("C_" + a, "C", a, lanes, speed, major ? 3 : 1, width, ReversedLine(in));
  }
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      if (i == j) continue;
      const bool straight_major = (base[i] == 0 && base[j] == 180) || (base[i] == 180 && base[j] == 0);
      net.routes.push_back({{"A" + std::to_string(i) + "_C", "C_A" + std::to_string(j)},
                            straight_major ? 2.5 : 1.0, true});
    }
  net.flow_veh_per_h = rng.Uniform(four ? 600 : 700, four ? 1100 : 1000);
  net.crossings = true;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      if (i != j) net.walks.push_back({"A" + std::to_string(i) + "_C", "C_A" + std::to_string(j)});
  net.flow_ped_per_h = rng.Uniform(300, 700);
  net.description = std::to_string(n) + " arms, " + std::to_string(major_lanes) + "/1 lanes, " + F(width) +
                    " m, crossings";
}

void BuildRoundabout(Rng& rng, PlainXml& xml, Network& net) {
  const int n = rng.UniformInt(3, 4);
  const double radius = rng.Uniform(14, 24), width = rng.Uniform(3.2, 3.8);
  const double rotation = rng.Uniform(0, 2 * kPi);
  const double speed = rng.Uniform(11.1, 13.9), ring_speed = rng.Uniform(7.0, 9.0);
  std::vector<double> angles;
  for (int i = 0; i < n; ++i) angles.push_back(rotation + (360.0 * i / n + rng.Uniform(-12, 12)) * kPi / 180.0);
  std::string ring_nodes, ring_edges;
  for (int i = 0; i < n; ++i) {
    const std::string r = "R" + std::to_string(i), a = "A" + std::to_string(i);
    const double length = rng.Uniform(100, 150);
    xml.Node(r, Polar(radius, angles[i]), "priority");
    xml.Node(a, Polar(radius + length, angles[i]), "dead_end");
    const Polyline in = Bowed(Polar(radius + length, angles[i]), Polar(radius, angles[i]), rng.Uniform(-5, 5));
    xml.Edge(a + "_" + r, a, r, 1, speed, 1, width, in);
    xml.Edge(r + "_" + a, r, a, 1, speed, 1, width, ReversedLine(in));
    ring_nodes += (i ? " " : "") + r;
  }
  for (int i = 0; i < n; ++i) {  // counter-clockwise ring (right-hand traffic)
    const int j = (i + 1) % n;
    double a0 = angles[i], a1 = angles[j];
    while (a1 <= a0) a1 += 2 * kPi;
    Polyline arc;
    for (int k = 0; k <= 12; ++k) arc.push_back(Polar(radius, a0 + (a1 - a0) * k / 12.0));
    const std::string id = "R" + std::to_string(i) + "_R" + std::to_string(j);
    xml.Edge(id, "R" + std::to_string(i), "R" + std::to_string(j), 1, ring_speed, 2, width, arc);
    ring_edges += (i ? " " : "") + id;
  }
  xml.edges << "  <roundabout nodes=\"" << ring_nodes << "\" edges=\"" << ring_edges << "\"/>\n";
  for (int i = 0; i < n; ++i)
    for (int k = 1; k < n; ++k) {
      Route route;
      route.edges.push_back("A" + std::to_string(i) + "_R" + std::to_string(i));
      for (int s = 0; s < k; ++s) {
        const int a = (i + s) % n, b = (i + s + 1) % n;
        route.edges.push_back("R" + std::to_string(a) + "_R" + std::to_string(b));
      }
      const int exit = (i + k) % n;
      route.edges.push_back("R" + std::to_string(exit) + "_A" + std::to_string(exit));
      route.bicycles = true;
      net.routes.push_back(route);
    }
  net.flow_veh_per_h = rng.Uniform(700, 1200);
  net.description = std::to_string(n) + " arms, radius " + F(radius) + " m";
}

void BuildMerge(Rng& rng, PlainXml& xml, Network& net) {
  const int lanes = rng.UniformInt(2, 3);
  const double width = rng.Uniform(3.4, 3.8), speed = rng.Uniform(25.0, 33.3);
  const double up = rng.Uniform(250, 350), acc = rng.Uniform(120, 220), down = rng.Uniform(250, 350);
  const double ramp_angle = rng.Uniform(6, 14) * kPi / 180.0, ramp_len = rng.Uniform(180, 260);
  const double rotation = rng.Uniform(0, 2 * kPi);
  const Pose2 frame{{0, 0}, rotation};
  auto P = [&](double x, double y) { return frame.ToParent({x, y}); };
  xml.Node("W", P(-up, 0), "dead_end");
  xml.Node("M", P(0, 0), "priority");
  xml.Node("M2", P(acc, 0), "priority");
  xml.Node("E", P(acc + down, 0), "dead_end");
  const Vec2 ramp_start = P(-ramp_len * std::cos(ramp_angle), -ramp_len * std::sin(ramp_angle) - lanes * width / 2);
  xml.Node("R", ramp_start, "dead_end");
  // Small bow only: the bowed edges meet the straight acceleration lane with a kink of
  // about 4 * bow / length rad, which at highway speed must stay small.
  const double bow = rng.Uniform(-2, 2);
  xml.Edge("W_M", "W", "M", lanes, speed, 3, width, Bowed(P(-up, 0), P(0, 0), bow));
  xml.Edge("R_M", "R", "M", 1, rng.Uniform(16.7, 22.2), 1, width, Bowed(ramp_start, P(0, 0), rng.Uniform(-8, 0)));
  xml.Edge("M_M2", "M", "M2", lanes + 1, speed, 3, width);
  xml.Edge("M2_E", "M2", "E", lanes, speed, 3, width, Bowed(P(acc, 0), P(acc + down, 0), -bow));
  for (int k = 0; k < lanes; ++k) xml.Connection("W_M", "M_M2", k, k + 1);
  xml.Connection("R_M", "M_M2", 0, 0);
  for (int k = 0; k < lanes; ++k) xml.Connection("M_M2", "M2_E", k + 1, k);  // lane 0 ends
  net.routes.push_back({{"W_M", "M_M2", "M2_E"}, 0.7, false});
  net.routes.push_back({{"R_M", "M_M2", "M2_E"}, 0.3, false});
  net.flow_veh_per_h = rng.Uniform(1500, 1000.0 * lanes + 800);
  net.description = std::to_string(lanes) + " lanes + ramp, acceleration lane " + F(acc) + " m";
}

void BuildMultiLane(Rng& rng, PlainXml& xml, Network& net) {
  const int lanes = rng.UniformInt(2, 4);
  const double width = rng.Uniform(3.0, 3.7), speed = rng.Uniform(16.7, 30.6);
  const double curvature = rng.Uniform(-1.5e-3, 1.5e-3);  // 1/m
  const double lengths[3] = {rng.Uniform(250, 350), rng.Uniform(250, 350), rng.Uniform(200, 300)};
  // Integrate a constant-curvature centreline; nodes at the segment ends.
  Polyline line{{0, 0}};
  double heading = rng.Uniform(0, 2 * kPi);
  std::vector<int> node_at{0};
  for (double len : lengths) {
    const int steps = static_cast<int>(len / 10.0);
    for (int k = 0; k < steps; ++k) {
      heading += curvature * (len / steps);
      line.push_back(line.back() + Polar(len / steps, heading));
    }
    node_at.push_back(static_cast<int>(line.size()) - 1);
  }
  const char* names[4] = {"A", "B", "C", "D"};
  for (int i = 0; i < 4; ++i) xml.Node(names[i], line[node_at[i]], i == 0 || i == 3 ? "dead_end" : "priority");
  for (int i = 0; i < 3; ++i) {
    const Polyline part(line.begin() + node_at[i], line.begin() + node_at[i + 1] + 1);
    const int n = i == 2 ? lanes - 1 : lanes;  // lane drop on the last segment
    xml.Edge(std::string(names[i]) + "_" + names[i + 1], names[i], names[i + 1], n, speed, 2, width, part);
  }
  for (int k = 0; k < lanes; ++k) xml.Connection("A_B", "B_C", k, k);
  for (int k = 1; k < lanes; ++k) xml.Connection("B_C", "C_D", k, k - 1);  // the right lane ends
  net.routes.push_back({{"A_B", "B_C", "C_D"}, 1.0, false});
  net.flow_veh_per_h = rng.Uniform(700.0 * lanes, 1100.0 * lanes);
  net.description = std::to_string(lanes) + " lanes, curvature " + F(curvature * 1000) + "/km";
}

}  // namespace

const char* ToString(LayoutKind kind) { return kLayoutNames[static_cast<int>(kind)]; }
const char* ToString(RareBehaviour b) { return kRareNames[static_cast<int>(b)]; }

std::optional<LayoutKind> ParseLayoutKind(const std::string& name) {
  for (int i = 0; i < kNumLayoutKinds; ++i)
    if (name == kLayoutNames[i]) return static_cast<LayoutKind>(i);
  return std::nullopt;
}

std::vector<LayoutKind> AllLayoutKinds() {
  std::vector<LayoutKind> all;
  for (int i = 0; i < kNumLayoutKinds; ++i) all.push_back(static_cast<LayoutKind>(i));
  return all;
}

double Rng::Uniform(double lo, double hi) {
  const double u = static_cast<double>(engine_() >> 11) * (1.0 / 9007199254740992.0);
  return lo + (hi - lo) * u;
}
int Rng::UniformInt(int lo, int hi) {
  return lo + static_cast<int>(engine_() % static_cast<uint64_t>(hi - lo + 1));
}
bool Rng::Bernoulli(double p) { return Uniform(0, 1) < p; }
double Rng::Exponential(double rate) { return -std::log(1.0 - Uniform(0, 1)) / rate; }
double Rng::Normal(double mean, double sd) {  // Box-Muller, one value per call
  const double u1 = 1.0 - Uniform(0, 1), u2 = Uniform(0, 1);
  return mean + sd * std::sqrt(-2.0 * std::log(u1)) * std::cos(2 * kPi * u2);
}

Network BuildNetwork(LayoutKind kind, Rng& rng, const std::string& work_dir,
                     const std::string& netconvert_binary) {
  Network net;
  net.kind = kind;
  PlainXml xml;
  switch (kind) {
    case LayoutKind::kRoundabout: BuildRoundabout(rng, xml, net); break;
    case LayoutKind::kHighwayMerge: BuildMerge(rng, xml, net); break;
    case LayoutKind::kMultiLane: BuildMultiLane(rng, xml, net); break;
    default: BuildStar(kind, rng, xml, net); break;
  }
  const std::string base = work_dir + "/layout";
  WriteText(base + ".nod.xml", "<nodes>\n" + xml.nodes.str() + "</nodes>\n");
  WriteText(base + ".edg.xml", "<edges>\n" + xml.edges.str() + "</edges>\n");
  const bool has_connections = !xml.connections.str().empty();
  if (has_connections) WriteText(base + ".con.xml", "<connections>\n" + xml.connections.str() + "</connections>\n");
  net.net_path = base + ".net.xml";
  ProcessSpec spec;
  spec.argv = {netconvert_binary, "--node-files", base + ".nod.xml", "--edge-files", base + ".edg.xml",
               "--output-file", net.net_path, "--no-turnarounds", "true", "--seed", "1",
               "--tls.cycle.time", std::to_string(rng.UniformInt(50, 90)),
               "--junctions.corner-detail", "8", "--no-warnings", "true", "--xml-validation", "never"};
  if (net.crossings)
    for (const char* arg : {"--sidewalks.guess", "true", "--crossings.guess", "true", "--walkingareas", "true"})
      spec.argv.push_back(arg);
  if (has_connections) {
    spec.argv.push_back("--connection-files");
    spec.argv.push_back(base + ".con.xml");
  }
  spec.log_path = work_dir + "/netconvert.log";
  spec.outputs = {net.net_path};
  RunProcess(spec);
  return net;
}

std::vector<Agent> WriteDemand(const Network& net, const DriverPopulation& pop, double end_s, Rng& rng,
                               const std::string& route_path) {
  COGDRIVE_CHECK(!net.routes.empty(), "network without routes");
  double total_weight = 0;
  for (const auto& r : net.routes) total_weight += r.weight;
  struct Departure {
    double time;
    int route;
  };
  std::vector<Departure> departures;
  for (int r = 0; r < static_cast<int>(net.routes.size()); ++r) {
    const double rate = net.flow_veh_per_h / 3600.0 * net.routes[r].weight / total_weight;  // veh/s
    for (double t = rng.Exponential(rate); t < end_s; t += rng.Exponential(rate)) departures.push_back({t, r});
  }
  // Persons: route -1 - w for walk w.
  const int num_walks = static_cast<int>(net.walks.size());
  if (num_walks > 0 && net.flow_ped_per_h > 0) {
    const double rate = net.flow_ped_per_h / 3600.0 / num_walks;  // persons/s per walk
    for (int w = 0; w < num_walks; ++w)
      for (double t = rng.Exponential(rate); t < end_s; t += rng.Exponential(rate)) departures.push_back({t, -1 - w});
  }
  std::sort(departures.begin(), departures.end(), [](const Departure& a, const Departure& b) {
    return a.time != b.time ? a.time < b.time : a.route < b.route;
  });
  std::ostringstream types, vehicles;
  std::vector<Agent> agents;
  int num_vehicles = 0, num_persons = 0;
  for (size_t k = 0; k < departures.size(); ++k) {
    if (departures[k].route < 0) {
      const Walk& walk = net.walks[static_cast<size_t>(-1 - departures[k].route)];
      Agent agent;
      agent.id = "p" + std::to_string(num_persons++);
      agent.pedestrian = true;
      agent.length_m = rng.Uniform(0.35, 0.5);
      agent.width_m = rng.Uniform(0.5, 0.65);
      const double speed_factor = std::clamp(rng.Normal(pop.ped_speed_factor_mean, pop.ped_speed_factor_sd), 0.6, 1.4);
      const std::string type = "t" + agent.id;
      types << "  <vType id=\"" << type << "\" vClass=\"pedestrian\" length=\"" << F(agent.length_m)
            << "\" width=\"" << F(agent.width_m) << "\" speedFactor=\"" << F(speed_factor) << "\"/>\n";
      vehicles << "  <person id=\"" << agent.id << "\" type=\"" << type << "\" depart=\"" << F(departures[k].time)
               << "\" departPos=\"" << F(-rng.Uniform(5, 30)) << "\">\n    <walk from=\"" << walk.from << "\" to=\""
               << walk.to << "\" arrivalPos=\"" << F(rng.Uniform(10, 30)) << "\"/>\n  </person>\n";
      agents.push_back(agent);
      continue;
    }
    const Route& route = net.routes[departures[k].route];
    Agent agent;
    agent.id = "v" + std::to_string(num_vehicles++);
    agent.bicycle = route.bicycles && rng.Bernoulli(pop.bicycle_share);
    const std::string type = "t" + agent.id;
    if (agent.bicycle) {
      agent.length_m = rng.Uniform(1.6, 1.9);
      agent.width_m = rng.Uniform(0.6, 0.75);
      types << "  <vType id=\"" << type << "\" vClass=\"bicycle\" length=\"" << F(agent.length_m) << "\" width=\""
            << F(agent.width_m) << "\" maxSpeed=\"" << F(rng.Uniform(4.5, 7.0)) << "\" minGap=\"1.0\" sigma=\""
            << F(rng.Uniform(0.2, 0.5)) << "\" speedFactor=\"1\"/>\n";
    } else {
      agent.length_m = rng.Uniform(4.0, 5.2);
      agent.width_m = rng.Uniform(1.7, 2.0);
      double speed_factor = std::clamp(rng.Normal(pop.speed_factor_mean, pop.speed_factor_sd), 0.75, 1.3);
      double sigma = rng.Uniform(pop.sigma_lo, pop.sigma_hi), tau = rng.Uniform(pop.tau_lo, pop.tau_hi);
      double min_gap = rng.Uniform(pop.min_gap_lo, pop.min_gap_hi);
      double accel = rng.Uniform(pop.accel_lo, pop.accel_hi), decel = rng.Uniform(pop.decel_lo, pop.decel_hi);
      double impatience = rng.Uniform(pop.impatience_lo, pop.impatience_hi);
      double jm_sigma_minor = rng.Uniform(pop.jm_sigma_minor_lo, pop.jm_sigma_minor_hi);
      double lc_assertive = rng.Uniform(pop.lc_assertive_lo, pop.lc_assertive_hi);
      double jm_ignore_foe = 0.0, jm_timegap_minor = 1.0, lc_cooperative = 1.0, lc_speed_gain = 1.0;
      std::string extra;  // further junction-model attributes
      if (pop.ignore_right_of_way_share > 0 && rng.Bernoulli(pop.ignore_right_of_way_share))
        agent.rare = RareBehaviour::kIgnoreRightOfWay;
      else if (rng.Bernoulli(pop.rare_driver_share))
        agent.rare = static_cast<RareBehaviour>(rng.UniformInt(1, kNumDrawnRare));
      switch (agent.rare) {
        case RareBehaviour::kIgnoreRightOfWay:  // foes, vehicles on the junction, red lights
          jm_ignore_foe = 1.0;
          impatience = 1.0;
          sigma = 0.1;
          speed_factor = std::max(speed_factor, 1.1);
          extra = " jmIgnoreJunctionFoeProb=\"1\" jmDriveAfterRedTime=\"1000\" jmDriveRedSpeed=\"100\""
                  " jmIgnoreKeepClearTime=\"0\"";
          break;
        case RareBehaviour::kForceRightOfWay:  // drives into the junction ignoring foes
          jm_ignore_foe = 1.0;
          impatience = 1.0;
          break;
        case RareBehaviour::kLateYield:  // accepts small gaps, brakes late for foes
          jm_timegap_minor = 0.2;
          jm_sigma_minor = 1.0;
          decel = 7.0;
          impatience = 1.0;
          break;
        case RareBehaviour::kHardBraking:  // dawdles and brakes hard
          sigma = 1.0;
          decel = 8.0;
          tau = 0.6;
          break;
        case RareBehaviour::kAggressiveCutIn:  // forces lane changes into small gaps
          lc_assertive = 5.0;
          lc_cooperative = 0.0;
          lc_speed_gain = 5.0;
          min_gap = 0.8;
          tau = 0.5;
          speed_factor = std::max(speed_factor, 1.15);
          break;
        case RareBehaviour::kNone: break;
      }
      types << "  <vType id=\"" << type << "\" length=\"" << F(agent.length_m) << "\" width=\"" << F(agent.width_m)
            << "\" speedFactor=\"" << F(speed_factor) << "\" sigma=\"" << F(sigma) << "\" tau=\"" << F(tau)
            << "\" minGap=\"" << F(min_gap) << "\" accel=\"" << F(accel) << "\" decel=\"" << F(decel)
            << "\" emergencyDecel=\"9.00\" impatience=\"" << F(impatience) << "\" jmIgnoreFoeProb=\""
            << F(jm_ignore_foe) << "\" jmIgnoreFoeSpeed=\"50\" jmSigmaMinor=\"" << F(jm_sigma_minor)
            << "\" jmTimegapMinor=\"" << F(jm_timegap_minor) << "\" lcAssertive=\"" << F(lc_assertive)
            << "\" lcCooperative=\"" << F(lc_cooperative) << "\" lcSpeedGain=\"" << F(lc_speed_gain) << "\"" << extra
            << "/>\n";
    }
    std::string edges;
    for (const auto& e : route.edges) edges += (edges.empty() ? "" : " ") + e;
    vehicles << "  <vehicle id=\"" << agent.id << "\" type=\"" << type << "\" depart=\"" << F(departures[k].time)
             << "\" departLane=\"best\" departSpeed=\"max\">\n    <route edges=\"" << edges
             << "\"/>\n  </vehicle>\n";
    agents.push_back(agent);
  }
  WriteText(route_path, "<routes>\n" + types.str() + vehicles.str() + "</routes>\n");
  return agents;
}

}  // namespace cogdrive::generate
