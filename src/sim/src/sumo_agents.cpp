#include "cogdrive/sim/sumo_agents.h"

#include <cmath>
#include <string>

#include "cogdrive/core/error.h"
#include "cogdrive/sim/agents.h"

#if COGDRIVE_HAVE_LIBSUMO
#include <libsumo/libsumo.h>
#include <unistd.h>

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

// libsumo runs one simulation per process: a co-simulated run holds this lock from start to
// end. A second SumoAgents on a thread that holds it would wait for itself: refused instead.
class SumoLock {
 public:
  SumoLock() {
    if (Held())
      throw Error(
          "--agents sumo: this thread already runs a SUMO co-simulation (libsumo runs one per "
          "process)");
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

}  // namespace

struct SumoAgents::Impl {
  SumoLock lock;  // first: released last
  const Scenario* scenario = nullptr;
  std::string ego_id, ego_sumo_id, work;
  int ego_track = -1, start_step = 0, last_step = 0;  // scene steps: the start, the last simulated
  bool loaded = false, ego_sized = false, ego_in_sumo = false;
  std::map<std::string, std::vector<int> > tracks_of;  // SUMO id -> scene tracks (log order)
  std::map<std::string, int> current;                  // SUMO id -> the track it drove last
  std::vector<char> driven;                            // per track: SUMO drove it at some step
  int replayed_steps = 0;
  double start_error_m = 0.0;

  ~Impl() {
    if (loaded) try {
        libsumo::Simulation::close();
      } catch (...) {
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
        person ? libsumo::Person::getPosition(id) : libsumo::Vehicle::getPosition(id);
    const double angle = person ? libsumo::Person::getAngle(id) : libsumo::Vehicle::getAngle(id);
    const double speed = person ? libsumo::Person::getSpeed(id) : libsumo::Vehicle::getSpeed(id);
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
          person ? libsumo::Person::getIDList() : libsumo::Vehicle::getIDList();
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
    try {
      loaded = true;  // close() also after a failed load
      libsumo::Simulation::load(args);
    } catch (const std::exception& e) {
      Fail("could not load the rebuilt simulation (" + work + ")", e);
    }
  }

  // Steps SUMO to the scene's step `start` and checks it against the log there.
  void RunToStart(const generate::SceneOrigin& origin, int start, double max_error_m) {
    // After n steps SUMO is at FCD time (n - 1) * 0.1 s (its outputs are written before the
    // clock advances): the FCD step of scene step k is origin.first_step + k.
    const int steps = origin.first_step + start + 1;
    try {
      for (int n = 0; n < steps; ++n) libsumo::Simulation::step();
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
        libsumo::Vehicle::setLength(m.ego_sumo_id, box.length_m);
        libsumo::Vehicle::setWidth(m.ego_sumo_id, box.width_m);
        m.ego_sized = true;
      }
      const Vec2 front = generate::SumoPositionFromCentre(box.center, box.heading, box.length_m);
      libsumo::Vehicle::moveToXY(m.ego_sumo_id, "", 0, front.x, front.y,
                                 generate::SumoAngleFromHeading(box.heading),
                                 /*keepRoute=*/1);
    }
    libsumo::Simulation::step();
  } catch (const std::exception& e) {
    m.Fail("step " + std::to_string(t), e);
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
