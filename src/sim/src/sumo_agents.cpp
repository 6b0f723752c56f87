#include "cogdrive/sim/sumo_agents.h"

#include <cmath>
#include <string>

#include "cogdrive/core/error.h"
#include "cogdrive/sim/agents.h"

#if COGDRIVE_HAVE_LIBSUMO
#include <arpa/inet.h>
#include <libsumo/libtraci.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <thread>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <map>
#include <mutex>
#include <unordered_set>
#include <vector>

#include "cogdrive/generate/generator.h"
#include "cogdrive/generate/scene_origin.h"
#include "cogdrive/generate/sumo_run.h"
#endif


namespace cogdrive::sim {

bool SumoOptions::IsValid(std::string* why) const {
  if (!(max_start_error_m > 0) || !std::isfinite(max_start_error_m)) {
    if (why) *why = "max_start_error_m: expected a finite value > 0";
    return false;
  }
  return true;
}

#if !COGDRIVE_HAVE_LIBSUMO

bool SumoAvailable() { return false; }

struct SumoAgents::Impl {};

SumoAgents::SumoAgents(const Scenario& scenario, const std::string&, int, const SumoOptions&) {
  throw Error("scene " + scenario.id +
              ": --agents sumo: built without libsumo (install Debian's sumo package, with "
              "libsumocpp.so and "
              "/usr/include/libsumo, and reconfigure)");
}
SumoAgents::~SumoAgents() = default;
void SumoAgents::Step(int, const EgoView*, Scenario*) {}
void SumoAgents::Summarise(AgentsSummary*) const {}

#else

bool SumoAvailable() { return true; }

namespace {

namespace fs = std::filesystem;

// libtraci sends every call to one current connection per process: a co-simulated run holds
// this lock from start to end. A second SumoAgents on a thread that holds it would wait for
// itself: refused instead.
class SumoLock {
 public:
  SumoLock() {
    if (Held())
      throw Error(
          "--agents sumo: this thread already runs a SUMO co-simulation (libtraci drives one at a "
          "time per process)");
    lock_ = std::unique_lock<std::mutex>(Mutex());
    Held() = true;
  }
  ~SumoLock() { Held() = false; }
  SumoLock(const SumoLock&) = delete;
  SumoLock& operator=(const SumoLock&) = delete;

 private:
  static std::mutex& Mutex() {
    static std::mutex m;
    return m;
  }
  static bool& Held() {
    thread_local bool held = false;
    return held;
  }
  std::unique_lock<std::mutex> lock_;
};

const SumoOptions& Validated(const SumoOptions& options) {
  std::string why;
  if (!options.IsValid(&why))
    throw ConfigError("sumo." + why.substr(0, why.find(':')), why.substr(why.find(':') + 2));
  return options;
}

// The SUMO vehicle of a scene track: "<id>#<n>" (a teleported vehicle's later part) is <id>.
std::string SumoId(const std::string& track_id) {
  const size_t hash = track_id.rfind('#');
  return hash == std::string::npos ? track_id : track_id.substr(0, hash);
}

// A TCP port free now (bound to port 0, read back, released).
int FreePort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  socklen_t len = sizeof(a);
  int port = 0;
  if (fd >= 0 && ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) == 0 &&
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0)
    port = ntohs(a.sin_port);
  if (fd >= 0) ::close(fd);
  if (port == 0) throw Error("--agents sumo: no free TCP port for SUMO's TraCI server");
  return port;
}

// Whether a socket listens on local TCP `port` (Linux: /proc/net/tcp, state 0A).
bool Listening(int port) {
  char want[8];
  std::snprintf(want, sizeof(want), ":%04X", port);
  for (const char* table : {"/proc/net/tcp", "/proc/net/tcp6"}) {
    std::ifstream in(table);
    std::string line;
    std::getline(in, line);  // header
    while (std::getline(in, line)) {
      std::istringstream row(line);
      std::string slot, local, remote, state;
      row >> slot >> local >> remote >> state;
      if (state == "0A" && local.size() >= 5 && local.compare(local.size() - 5, 5, want) == 0) return true;
    }
  }
  return false;
}

// Waits (up to 60 s, 5 ms polls) until `port` listens, false if `pid` ends first or it times out.
bool WaitListening(int port, pid_t pid) {
  for (int i = 0; i < 12000; ++i) {
    if (Listening(port)) return true;
    int status = 0;
    if (::waitpid(pid, &status, WNOHANG) == pid) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return false;
}

}  // namespace

struct SumoAgents::Impl {
  SumoLock lock;  // first: released last
  const Scenario* scenario = nullptr;
  std::string ego_id, ego_sumo_id, work, label;  // label: the TraCI connection
  pid_t server = -1;                              // the sumo process
  int ego_track = -1, start_step = 0, last_step = 0;  // scene steps: the start, the last simulated
  bool loaded = false, ego_sized = false, ego_in_sumo = false;
  std::map<std::string, std::vector<int> > tracks_of;  // SUMO id -> scene tracks (log order)
  std::map<std::string, int> current;                  // SUMO id -> the track it drove last
  std::vector<char> driven;                            // per track: SUMO drove it at some step
  int replayed_steps = 0;
  double start_error_m = 0.0;

  ~Impl() {
    if (loaded) try {
        libtraci::Simulation::switchConnection(label);
        libtraci::Simulation::close();
      } catch (...) {
      }
    if (server > 0) {  // reap it; after a failed connection it may still run
      int status = 0;
      if (::waitpid(server, &status, WNOHANG) == 0) {
        ::kill(server, SIGKILL);
        ::waitpid(server, &status, 0);
      }
    }
    std::error_code ec;
    if (!work.empty()) fs::remove_all(work, ec);
  }

  [[noreturn]] void Fail(const std::string& what, const std::exception& e) const {
    throw Error("scene " + scenario->id + ": SUMO " + what + ": " + e.what());
  }

  // The scene track SUMO vehicle/person `id` is at `step`, or -1 (not in the scene).
  int Resolve(const std::string& id, int step) {
    auto it = tracks_of.find(id);
    if (it == tracks_of.end()) return -1;
    int track = it->second.front();
    auto cur = current.find(id);
    if (cur != current.end()) track = cur->second;
    for (int candidate : it->second)
      if (scenario->tracks[candidate].ValidAt(step)) track = candidate;
    current[id] = track;
    return track;
  }

  // SUMO's state of vehicle or person `id` as a scene state (the FCD reader's conversion).
  AgentState StateOf(const std::string& id, bool person, double length_m) const {
    const libsumo::TraCIPosition p =
        person ? libtraci::Person::getPosition(id) : libtraci::Vehicle::getPosition(id);
    const double angle = person ? libtraci::Person::getAngle(id) : libtraci::Vehicle::getAngle(id);
    const double speed = person ? libtraci::Person::getSpeed(id) : libtraci::Vehicle::getSpeed(id);
    const double heading = generate::HeadingFromSumoAngle(angle);
    const Vec2 c = generate::CentreFromSumoPosition({p.x, p.y}, heading, length_m, person);
    AgentState s;
    s.valid = true;
    s.x = c.x;
    s.y = c.y;
    s.heading = WrapAngle(heading);
    s.vx = speed * std::cos(heading);
    s.vy = speed * std::sin(heading);
    return s;
  }

  // Calls f(track, state) for every SUMO vehicle and person that is a scene track (the ego
  // excluded) at `step`; returns whether the ego is in SUMO.
  template <class F>
  bool ForEachAgent(int step, F&& f) {
    bool ego = false;
    for (bool person : {false, true}) {
      const std::vector<std::string> ids =
          person ? libtraci::Person::getIDList() : libtraci::Vehicle::getIDList();
      for (const std::string& id : ids) {
        if (!person && id == ego_sumo_id) {
          ego = true;
          continue;
        }
        const int track = Resolve(id, step);
        if (track < 0 || track == ego_track) continue;
        f(track, StateOf(id, person, AgentBoxSize(scenario->tracks[track]).length_m));
      }
    }
    return ego;
  }

  void Load(const generate::SceneOrigin& origin, const std::string& work_base) {
    static std::atomic<int> counter{0};
    work = (work_base.empty() ? fs::temp_directory_path().string() : work_base) +
           "/cogdrive-sumo-" + std::to_string(::getpid()) + "-" + std::to_string(counter++);
    fs::remove_all(work);
    fs::create_directories(work);
    generate::Rng rng = generate::TaskRng(origin.options, origin.task_index);
    generate::TaskSimulation task =
        generate::PrepareTask(origin.options, origin.task_index, work, rng);
    task.sumo.fcd_file.clear();  // states come through libsumo
    std::vector<std::string> args = generate::SumoArguments(task.sumo);
    args.insert(args.end(), {"--log", task.sumo.log_file});
    // SUMO runs in its own process, driven through libtraci: a crash inside SUMO (1.15
    // segfaults in MSLaneChanger::continueChange on highway_merge-4242-6-22-v32) ends this
    // run with an error instead of the whole batch. Started here (not by
    // libtraci::Simulation::start, which polls the port once a second and prints each retry):
    // its output goes to the log, and the connection is made once SUMO listens.
    // A write to a SUMO that died raises SIGPIPE, whose default action ends this process:
    // ignored (once, unless the program installed a handler), so the write fails instead.
    static const bool sigpipe_ignored = [] {
      struct sigaction old_action {};
      if (::sigaction(SIGPIPE, nullptr, &old_action) == 0 && old_action.sa_handler == SIG_DFL)
        ::signal(SIGPIPE, SIG_IGN);
      return true;
    }();
    (void)sigpipe_ignored;
    const int port = FreePort();
    args.insert(args.begin(), task.sumo.sumo_binary);
    args.insert(args.end(), {"--remote-port", std::to_string(port), "--num-clients", "1"});
    try {
      server = generate::StartProcess({args, work + "/sumo.out", {}});
    } catch (const Error& e) {
      throw Error("scene " + scenario->id + ": --agents sumo: " + e.what());
    }
    if (!WaitListening(port, server))
      throw Error("scene " + scenario->id + ": --agents sumo: the sumo process did not open its TraCI port " +
                  std::to_string(port) + " (its output: " + work + "/sumo.out)");
    static std::atomic<int> connections{0};
    label = "cogdrive-" + std::to_string(::getpid()) + "-" + std::to_string(connections++);
    try {
      loaded = true;  // close() also after a failed connection
      libtraci::Simulation::init(port, 1, "localhost", label);
    } catch (const std::exception& e) {
      Fail("could not connect to the rebuilt simulation (" + work + ")", e);
    }
  }

  // Steps SUMO to the scene's step `start` and checks it against the log there.
  void RunToStart(const generate::SceneOrigin& origin, int start, double max_error_m) {
    // After n steps SUMO is at FCD time (n - 1) * 0.1 s (its outputs are written before the
    // clock advances): the FCD step of scene step k is origin.first_step + k.
    const int steps = origin.first_step + start + 1;
    try {
      for (int n = 0; n < steps; ++n) libtraci::Simulation::step();
    } catch (const std::exception& e) {
      Fail("stepping to the start", e);
    }
    std::string worst;
    ego_in_sumo = ForEachAgent(start, [&](int track, const AgentState& s) {
      const Track& t = scenario->tracks[track];
      if (!t.ValidAt(start)) return;
      const double error = Distance(s.position(), t.states[start].position());
      if (error > start_error_m) start_error_m = error, worst = t.id;
    });
    if (!ego_in_sumo)
      throw Error("scene " + scenario->id + ": ego '" + ego_id + "' (SUMO vehicle " + ego_sumo_id +
                  ") is not in the rebuilt SUMO simulation at the start step " +
                  std::to_string(start));
    if (start_error_m > max_error_m)
      throw Error("scene " + scenario->id +
                  ": the rebuilt SUMO simulation does not reproduce the log at the start (agent " +
                  worst + " " + std::to_string(start_error_m) +
                  " m from its logged position, more than sumo.max_start_error_m " +
                  std::to_string(max_error_m) +
                  "): generated by another version of the generator?");
  }
};

SumoAgents::SumoAgents(const Scenario& scenario, const std::string& ego_id, int start_step,
                       const SumoOptions& options)
    : impl_((Validated(options), std::make_unique<Impl>())) {
  Impl& m = *impl_;
  m.scenario = &scenario;
  m.ego_id = ego_id;
  m.ego_sumo_id = SumoId(ego_id);
  m.start_step = m.last_step = start_step;
  m.driven.assign(scenario.tracks.size(), 0);
  for (size_t i = 0; i < scenario.tracks.size(); ++i) {
    m.tracks_of[SumoId(scenario.tracks[i].id)].push_back(static_cast<int>(i));
    if (scenario.tracks[i].id == ego_id) m.ego_track = static_cast<int>(i);
  }
  const generate::SceneOrigin origin =
      generate::GeneratedSceneOrigin(scenario, options.generate_config);
  m.Load(origin, options.work_dir);
  m.RunToStart(origin, start_step, options.max_start_error_m);
}

SumoAgents::~SumoAgents() = default;

void SumoAgents::Step(int t, const EgoView* ego_next, Scenario* scene) {
  Impl& m = *impl_;
  const Scenario& log = *m.scenario;
  try {
    if (ego_next && m.ego_in_sumo) {
      const OrientedBox& box = ego_next->box;
      if (!m.ego_sized) {
        libtraci::Vehicle::setLength(m.ego_sumo_id, box.length_m);
        libtraci::Vehicle::setWidth(m.ego_sumo_id, box.width_m);
        m.ego_sized = true;
      }
      const Vec2 front = generate::SumoPositionFromCentre(box.center, box.heading, box.length_m);
      libtraci::Vehicle::moveToXY(m.ego_sumo_id, "", 0, front.x, front.y,
                                 generate::SumoAngleFromHeading(box.heading),
                                 /*keepRoute=*/1);
    }
    libtraci::Simulation::step();
  } catch (const std::exception& e) {
    m.Fail("step " + std::to_string(t) + " (the sumo process ended or refused the step)", e);
  }
  m.last_step = t + 1;
  std::vector<char> set(log.tracks.size(), 0);
  try {
    m.ego_in_sumo = m.ForEachAgent(t + 1, [&](int track, const AgentState& s) {
      Track& tr = scene->tracks[track];
      if (t + 1 >= static_cast<int>(tr.states.size())) return;
      tr.states[t + 1] = s;
      set[track] = 1;
      m.driven[track] = 1;
    });
  } catch (const std::exception& e) {
    m.Fail("reading the agents at step " + std::to_string(t + 1), e);
  }
  // Agents SUMO does not have now replay their log.
  for (size_t i = 0; i < log.tracks.size(); ++i) {
    if (set[i] || static_cast<int>(i) == m.ego_track ||
        t + 1 >= static_cast<int>(log.tracks[i].states.size()))
      continue;
    const AgentState& logged = log.tracks[i].states[t + 1];
    scene->tracks[i].states[t + 1] = logged;
    if (logged.valid) ++m.replayed_steps;
  }
}

void SumoAgents::Summarise(AgentsSummary* s) const {
  const Impl& m = *impl_;
  s->policy = "sumo";
  s->reactive = s->replay = 0;
  s->reactive_ids.clear();
  s->replayed_ids.clear();
  for (size_t i = 0; i < m.scenario->tracks.size(); ++i) {
    if (static_cast<int>(i) == m.ego_track) continue;
    const std::string& id = m.scenario->tracks[i].id;
    if (m.driven[i]) {
      ++s->reactive;
      s->reactive_ids.insert(id);
    } else {
      ++s->replay;
      const Track& t = m.scenario->tracks[i];
      bool logged = false;  // in the log at a step SUMO simulated
      for (int k = m.start_step + 1;
           k <= std::min(m.last_step, static_cast<int>(t.states.size()) - 1) && !logged; ++k)
        logged = t.states[k].valid;
      s->replayed_ids[id] = logged ? "not in SUMO during the run" : "not in the log during the run";
    }
  }
  s->replayed_steps = m.replayed_steps;
  s->sumo_start_error_m = m.start_error_m;
}

#endif

}  // namespace cogdrive::sim
