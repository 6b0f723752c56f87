#include "cogdrive/generate/generator.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <mutex>
#include <ostream>
#include <sstream>
#include <thread>

#include "cogdrive/core/error.h"
#include "cogdrive/core/hash.h"
#include "cogdrive/generate/sumo_net.h"
#include "cogdrive/generate/sumo_run.h"
#include "cogdrive/map/polyline.h"
#include "selection.h"

namespace cogdrive::generate {

namespace fs = std::filesystem;

namespace {

constexpr double kStep = 0.1;  // s, SUMO step = scene step

uint64_t SplitMix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

struct AgentTrack {
  std::string id;
  const Agent* agent = nullptr;
  int first_step = 0;
  std::vector<AgentState> states;  // consecutive steps from first_step
  bool ValidAt(int step) const { return step >= first_step && step < first_step + static_cast<int>(states.size()); }
  const AgentState& At(int step) const { return states[step - first_step]; }
};

// FCD samples -> centre states, split at gaps (teleports).
std::vector<AgentTrack> ToAgentTracks(const std::map<std::string, FcdTrack>& fcd,
                                      const std::map<std::string, const Agent*>& agents) {
  std::vector<AgentTrack> out;
  for (const auto& [id, track] : fcd) {
    auto it = agents.find(id);
    if (it == agents.end()) continue;
    const Agent* agent = it->second;
    size_t begin = 0;
    int part = 0;
    while (begin < track.samples.size()) {
      size_t end = begin + 1;
      while (end < track.samples.size() && track.samples[end].step == track.samples[end - 1].step + 1) ++end;
      const int n = static_cast<int>(end - begin);
      AgentTrack t;
      t.id = part == 0 ? id : id + "#" + std::to_string(part);
      t.agent = agent;
      t.first_step = track.samples[begin].step;
      t.states.resize(n);
      std::vector<Vec2> dir(n);
      for (int k = 0; k < n; ++k) {
        const double h = HeadingFromSumoAngle(track.samples[begin + k].angle_deg);
        dir[k] = {std::cos(h), std::sin(h)};
      }
      for (int k = 0; k < n; ++k) {
        Vec2 sum{0, 0};
        for (int q = std::max(0, k - 3); q <= std::min(n - 1, k + 3); ++q) sum = sum + dir[q];
        const double h = Norm(sum) > 1e-9 ? std::atan2(sum.y, sum.x) : std::atan2(dir[k].y, dir[k].x);
        AgentState& s = t.states[k];
        s.valid = true;
        s.heading = h;
        const Vec2 centre = CentreFromSumoPosition({track.samples[begin + k].x, track.samples[begin + k].y}, h,
                                                   agent->length_m, agent->pedestrian);
        s.x = centre.x;
        s.y = centre.y;
      }
      // Lane polylines have kinks (junction corners, edge joints): smooth the centre path
      // over +-0.3 s as well, so velocities and accelerations stay physical.
      {
        std::vector<Vec2> raw(n);
        for (int k = 0; k < n; ++k) raw[k] = t.states[k].position();
        for (int k = 0; k < n; ++k) {
          const int h = std::min({3, k, n - 1 - k});  // symmetric window: no lag at the ends
          Vec2 sum{0, 0};
          for (int q = k - h; q <= k + h; ++q) sum = sum + raw[q];
          t.states[k].x = sum.x / (2 * h + 1);
          t.states[k].y = sum.y / (2 * h + 1);
        }
      }
      for (int k = 0; k < n; ++k) {
        if (n == 1) {
          const double v = track.samples[begin].speed;
          t.states[k].vx = v * std::cos(t.states[k].heading);
          t.states[k].vy = v * std::sin(t.states[k].heading);
          continue;
        }
        const int a = std::max(0, k - 1), b = std::min(n - 1, k + 1);
        t.states[k].vx = (t.states[b].x - t.states[a].x) / ((b - a) * kStep);
        t.states[k].vy = (t.states[b].y - t.states[a].y) / ((b - a) * kStep);
      }
      out.push_back(std::move(t));
      begin = end;
      ++part;
    }
  }
  return out;
}

// Oriented boxes overlap (separating-axis test).
bool BoxesOverlap(const AgentState& a, double la, double wa, const AgentState& b, double lb, double wb) {
  const Vec2 d = b.position() - a.position();
  if (Norm(d) > 0.5 * (std::hypot(la, wa) + std::hypot(lb, wb))) return false;
  const Vec2 axes[4] = {{std::cos(a.heading), std::sin(a.heading)},
                        {-std::sin(a.heading), std::cos(a.heading)},
                        {std::cos(b.heading), std::sin(b.heading)},
                        {-std::sin(b.heading), std::cos(b.heading)}};
  for (const Vec2& axis : axes) {
    const double ra = 0.5 * la * std::abs(Dot(axes[0], axis)) + 0.5 * wa * std::abs(Dot(axes[1], axis));
    const double rb = 0.5 * lb * std::abs(Dot(axes[2], axis)) + 0.5 * wb * std::abs(Dot(axes[3], axis));
    if (std::abs(Dot(d, axis)) > ra + rb) return false;
  }
  return true;
}

struct Window {
  int start, obs_last, end;  // steps [start, end)
};

Polyline FuturePath(const AgentTrack& t, const Window& w) {
  Polyline line;
  for (int s = std::max(w.obs_last, t.first_step); s < w.end && t.ValidAt(s); ++s) line.push_back(t.At(s).position());
  return line;
}

bool Conflict(const AgentTrack& i, const Polyline& path_i, const AgentTrack& j, const Window& w,
              const GenerateOptions& o) {
  if (!j.ValidAt(w.obs_last)) return false;
  const Polyline path_j = FuturePath(j, w);
  if (path_j.size() < 10) return false;
  const double r = o.conflict_radius_m;
  // Quick reject: the paths' bounding boxes are farther apart than r.
  auto bbox = [](const Polyline& l) {
    double x0 = l[0].x, x1 = l[0].x, y0 = l[0].y, y1 = l[0].y;
    for (Vec2 p : l) x0 = std::min(x0, p.x), x1 = std::max(x1, p.x), y0 = std::min(y0, p.y), y1 = std::max(y1, p.y);
    return std::array<double, 4>{x0, y0, x1, y1};
  };
  const auto bi = bbox(path_i), bj = bbox(path_j);
  if (bi[0] > bj[2] + r || bj[0] > bi[2] + r || bi[1] > bj[3] + r || bj[1] > bi[3] + r) return false;
  if (Project(path_i, path_j.front()).distance < r) return false;  // j already on i's path
  if (Project(path_j, path_i.front()).distance < r) return false;  // i already on j's path
  const int gap = static_cast<int>(std::lround(o.max_conflict_time_gap_s / kStep));
  const int ni = static_cast<int>(path_i.size()), nj = static_cast<int>(path_j.size());
  for (int a = 0; a < ni; ++a)
    for (int b = std::max(0, a - gap); b < std::min(nj, a + gap + 1); ++b)
      if (Distance(path_i[a], path_j[b]) < r) return true;
  return false;
}

Scenario MakeScene(const std::vector<const AgentTrack*>& tracks, const AgentTrack& focal, const Window& w,
                   const GenerateOptions& o, const std::shared_ptr<const Map>& map, LayoutKind layout,
                   int task_index, int window_index) {
  Scenario s;
  s.source = "generated";
  s.city = ToString(layout);
  s.id = std::string(ToString(layout)) + "-" + std::to_string(o.seed) + "-" + std::to_string(task_index) + "-" +
         std::to_string(window_index) + "-" + focal.id;
  s.source_path = GeneratedSourcePath(s);
  s.dt_s = kStep;
  s.num_timesteps = w.end - w.start;
  s.num_observed = w.obs_last - w.start + 1;
  for (int k = w.start; k < w.end; ++k) s.timestamps_ns.push_back(static_cast<int64_t>(k) * 100000000);
  s.focal_track_id = focal.id;
  s.map = map;
  for (const AgentTrack* t : tracks) {
    Track track;
    track.id = t->id;
    track.type = t->agent->pedestrian ? ObjectType::kPedestrian
                 : t->agent->bicycle  ? ObjectType::kCyclist
                                      : ObjectType::kVehicle;
    track.category = t == &focal ? TrackCategory::kFocal : TrackCategory::kUnscored;
    track.length_m = t->agent->length_m;
    track.width_m = t->agent->width_m;
    track.states.resize(s.num_timesteps);
    for (int k = w.start; k < w.end; ++k)
      if (t->ValidAt(k)) track.states[k - w.start] = t->At(k);
    s.tracks.push_back(std::move(track));
  }
  s.interaction_labels = ComputeInteractionLabels(s, o.interaction);
  for (const auto& label : s.interaction_labels)
    for (auto& track : s.tracks)
      if (track.id == label.neighbor_id) track.category = TrackCategory::kScored;
  ApplyRealism(o.realism, SplitMix64(o.seed ^ Fnv1a(s.id)), &s);
  s.tags["layout"] = ToString(layout);
  s.tags["seed"] = std::to_string(o.seed);
  s.tags["task"] = std::to_string(task_index);
  s.tags["timing"] = o.timing == Timing::kAv2 ? "av2" : "interaction";
  return s;
}

}  // namespace

bool GenerateOptions::IsValid(std::string* why) const {
  auto fail = [&](const std::string& msg) {
    if (why) *why = msg;
    return false;
  };
  if (out_dir.empty()) return fail("out_dir: required");
  if (num_scenes < 1) return fail("num_scenes: expected >= 1");
  if (layouts.empty()) return fail("layouts: expected at least one");
  if (!(rare_share >= 0.0 && rare_share <= 1.0)) return fail("rare_share: expected 0..1");
  if (!(collision_share >= 0.0 && collision_share <= rare_share))
    return fail("collision_share: expected 0..rare_share (collisions are rare-behaviour scenes)");
  if (!(sim_duration_s > warmup_s + (num_observed() + num_future()) * kStep))
    return fail("sim_duration_s: must exceed warmup_s plus one scene");
  if (!(window_stride_s >= kStep)) return fail("window_stride_s: expected >= 0.1");
  if (scenes_per_window < 1) return fail("scenes_per_window: expected >= 1");
  if (max_scenes_per_task < 1) return fail("max_scenes_per_task: expected >= 1");
  if (!(conflict_radius_m > 0)) return fail("conflict_radius_m: expected > 0");
  if (!(max_conflict_time_gap_s >= 0)) return fail("max_conflict_time_gap_s: expected >= 0");
  if (scenes_per_shard < 1) return fail("scenes_per_shard: expected >= 1");
  if (num_threads < 0) return fail("num_threads: expected >= 0");
  if (parts < 1) return fail("parts: expected >= 1");
  if (part < 0 || part >= parts) return fail("part: expected 0..parts-1 (" + std::to_string(parts - 1) + ")");
  if (part_tasks < 0) return fail("part_tasks: expected >= 0 (0: DefaultPartTasks)");
  std::string inner;
  if (!interaction.IsValid(&inner)) return fail("interaction." + inner);
  if (!realism.IsValid(&inner)) return fail(inner);
  return true;
}

int WindowsPerTask(const GenerateOptions& o) {
  const int length = o.num_observed() + o.num_future();
  const int stride = static_cast<int>(std::lround(o.window_stride_s / kStep));
  const int first = static_cast<int>(std::lround(o.warmup_s / kStep));
  const int last_step = static_cast<int>(std::lround(o.sim_duration_s / kStep));
  return first + length <= last_step ? (last_step - length - first) / stride + 1 : 0;
}

void CheckTools(const GenerateOptions& options) {
  for (const std::string& tool : {options.sumo_binary, options.netconvert_binary})
    if (FindOnPath(tool).empty()) throw Error(tool + " not found on PATH: install the Debian package sumo");
}

Rng TaskRng(const GenerateOptions& o, int task_index) {
  return Rng(SplitMix64(SplitMix64(o.seed) ^ static_cast<uint64_t>(task_index)));
}

TaskSimulation PrepareTask(const GenerateOptions& o, int task_index, const std::string& work_dir, Rng& rng) {
  TaskSimulation task;
  task.layout = o.layouts[task_index % o.layouts.size()];
  task.network = BuildNetwork(task.layout, rng, work_dir, o.netconvert_binary);
  task.map = ReadSumoNet(task.network.net_path).map;
  DriverPopulation population = o.population;
  population.rare_driver_share = std::min(1.0, 1.5 * o.rare_share);
  population.ignore_right_of_way_share = o.collision_share > 0 ? std::min(1.0, 0.05 + 2.0 * o.collision_share) : 0.0;
  task.agents = WriteDemand(task.network, population, o.sim_duration_s - 10.0, rng, work_dir + "/demand.rou.xml");
  SumoRunOptions& run = task.sumo;
  run.sumo_binary = o.sumo_binary;
  run.net_file = task.network.net_path;
  run.route_file = work_dir + "/demand.rou.xml";
  run.fcd_file = work_dir + "/fcd.xml";
  run.log_file = work_dir + "/sumo.log";
  run.end_s = o.sim_duration_s;
  run.seed = static_cast<int>(rng.Next() % 1000000);
  return task;
}

std::vector<Scenario> RunTask(const GenerateOptions& o, int task_index, TaskStats* stats) {
  Rng rng = TaskRng(o, task_index);
  const LayoutKind layout = o.layouts[task_index % o.layouts.size()];
  const std::string work = (o.work_dir.empty() ? o.out_dir + "/.work" : o.work_dir) + "/task-" +
                           std::to_string(task_index);
  fs::create_directories(work);
  struct Cleanup {
    std::string dir;
    bool keep;
    ~Cleanup() {
      std::error_code ec;
      if (!keep) fs::remove_all(dir, ec);
    }
  } cleanup{work, o.keep_work};

  TaskSimulation task = PrepareTask(o, task_index, work, rng);
  const std::shared_ptr<const Map> map = task.map;
  RunSumo(task.sumo);
  std::map<std::string, const Agent*> by_id;
  for (const Agent& a : task.agents) by_id[a.id] = &a;
  const std::vector<AgentTrack> tracks = ToAgentTracks(ReadFcd(task.sumo.fcd_file, kStep), by_id);

  TaskStats local;
  local.agents = static_cast<int>(tracks.size());
  std::vector<Scenario> scenes;
  const int length = o.num_observed() + o.num_future();
  const int stride = static_cast<int>(std::lround(o.window_stride_s / kStep));
  const int last_step = static_cast<int>(std::lround(o.sim_duration_s / kStep));
  int window_index = 0;
  for (int start = static_cast<int>(std::lround(o.warmup_s / kStep)); start + length <= last_step;
       start += stride, ++window_index) {
    const Window w{start, start + o.num_observed() - 1, start + length};
    ++local.windows;
    std::vector<const AgentTrack*> present;
    for (const auto& t : tracks)
      if (t.first_step < w.end && t.first_step + static_cast<int>(t.states.size()) > w.start) present.push_back(&t);
    // Overlaps in the window: allowed only where a rare driver is involved.
    bool bad_overlap = false;
    const AgentTrack* collider = nullptr;  // the rare driver of a rare-behaviour collision
    const double m = o.overlap_margin_m;
    for (size_t a = 0; a < present.size() && !bad_overlap; ++a)
      for (size_t b = a + 1; b < present.size() && !bad_overlap; ++b)
        for (int k = w.start; k < w.end; ++k) {
          const AgentTrack &ta = *present[a], &tb = *present[b];
          if (!ta.ValidAt(k) || !tb.ValidAt(k)) continue;
          if (!BoxesOverlap(ta.At(k), ta.agent->length_m - 2 * m, ta.agent->width_m - 2 * m, tb.At(k),
                            tb.agent->length_m - 2 * m, tb.agent->width_m - 2 * m))
            continue;
          if (ta.agent->rare != RareBehaviour::kNone || tb.agent->rare != RareBehaviour::kNone) {
            if (!collider) collider = ta.agent->rare != RareBehaviour::kNone ? &ta : &tb;
          } else {
            bad_overlap = true;
          }
          break;
        }
    if (bad_overlap) {
      ++local.rejected_overlap;
      continue;
    }
    if (collider && o.collision_share <= 0) {  // collisions only when requested
      ++local.collision_windows;
      continue;
    }
    // Focal candidates with at least one conflict, split by rare involvement.
    struct Candidate {
      const AgentTrack* track;
      const AgentTrack* rare_agent;  // focal or a conflict partner with a rare behaviour
    };
    std::vector<Candidate> rare_pool, normal_pool;
    for (const AgentTrack* i : present) {
      if (i->agent->bicycle || i->agent->pedestrian || !i->ValidAt(w.start) || !i->ValidAt(w.end - 1)) continue;
      const Polyline path_i = FuturePath(*i, w);
      const AgentTrack* rare_agent = i->agent->rare != RareBehaviour::kNone ? i : nullptr;
      bool any = false;
      for (const AgentTrack* j : present) {
        if (j == i || !Conflict(*i, path_i, *j, w, o)) continue;
        any = true;
        if (!rare_agent && j->agent->rare != RareBehaviour::kNone) rare_agent = j;
      }
      if (!any) continue;
      if (collider) rare_agent = collider;  // a collision window: every scene shows it
      (rare_agent ? rare_pool : normal_pool).push_back({i, rare_agent});
    }
    // Up to scenes_per_window candidates from each pool; Generate chooses among them.
    for (auto* pool : {&rare_pool, &normal_pool})
      for (int pick = 0; pick < o.scenes_per_window && !pool->empty(); ++pick) {
        const size_t k = static_cast<size_t>(rng.Next() % pool->size());
        const Candidate c = (*pool)[k];
        pool->erase(pool->begin() + static_cast<std::ptrdiff_t>(k));
        Scenario s = MakeScene(present, *c.track, w, o, map, layout, task_index, window_index);
        s.tags["rare"] = c.rare_agent ? ToString(c.rare_agent->agent->rare) : "none";
        s.tags["rare_agent"] = c.rare_agent ? c.rare_agent->id : "";
        s.tags["collision"] = collider ? "1" : "0";
        ValidateScenario(s);
        scenes.push_back(std::move(s));
      }
  }
  if (stats) *stats = local;
  return scenes;
}

SceneCounts CountScenes(const std::vector<Scenario>& scenes) {
  SceneCounts c;
  for (const Scenario& s : scenes) {
    const bool collision = s.tags.count("collision") && s.tags.at("collision") == "1";
    const bool rare = !s.RareBehaviour().empty();
    (collision ? c.collision : rare ? c.rare : c.normal) += 1;
  }
  return c;
}

std::vector<Scenario> SelectScenes(std::vector<Scenario> candidates, const SceneCounts& take) {
  std::vector<int> pool_of(candidates.size());
  std::vector<std::vector<size_t>> pools(3);  // collision, rare, normal
  for (size_t k = 0; k < candidates.size(); ++k) {
    const Scenario& s = candidates[k];
    const bool collision = s.tags.count("collision") && s.tags.at("collision") == "1";
    const bool rare = !s.RareBehaviour().empty();
    pools[collision ? 0 : rare ? 1 : 2].push_back(k);
  }
  const int wanted[3] = {take.collision, take.rare, take.normal};
  std::vector<size_t> chosen;
  for (int p = 0; p < 3; ++p) {
    const size_t n = pools[p].size(), m = std::min<size_t>(n, static_cast<size_t>(std::max(0, wanted[p])));
    for (size_t k = 0; k < m; ++k) chosen.push_back(pools[p][k * n / m]);  // evenly spread
  }
  std::sort(chosen.begin(), chosen.end());
  std::vector<Scenario> out;
  for (size_t k : chosen) out.push_back(std::move(candidates[k]));
  return out;
}

void AddToSummary(const Scenario& scene, GenerateSummary* summary) {
  ++summary->num_scenes;
  auto tag = [&](const char* key) {
    auto it = scene.tags.find(key);
    return it == scene.tags.end() ? std::string("?") : it->second;
  };
  ++summary->layouts[tag("layout")];
  ++summary->rare[tag("rare")];
  if (tag("collision") == "1") ++summary->collisions;
  for (const char* mode : {"yield", "neutral", "aggressive"}) summary->modes.emplace(mode, 0);
  for (const auto& label : scene.interaction_labels) ++summary->modes[InteractionModeName(label.mode)];
}

std::string GenerateSummary::BriefReport() const {
  std::ostringstream s;
  s << num_scenes << " scenes from " << num_tasks << " simulations (of tasks 0.." << tasks_spanned - 1 << ") in "
    << shard_paths.size() << " shard(s), "
    << static_cast<int>(seconds * 10) / 10.0 << " s (" << (seconds > 0 ? static_cast<int>(num_scenes / seconds) : 0)
    << " scenes/s); " << rejected_overlap_windows << " windows rejected for overlaps";
  return s.str();
}

std::string GenerateSummary::Histogram() const {
  std::ostringstream s;
  auto table = [&](const char* title, const std::map<std::string, int>& counts) {
    int total = 0;
    for (const auto& [k, n] : counts) total += n;
    s << title << " (" << total << ")\n";
    for (const auto& [k, n] : counts) {
      char line[128];
      const double share = total ? 100.0 * n / total : 0.0;
      std::snprintf(line, sizeof line, "  %-20s %7d  %5.1f%%  ", k.c_str(), n, share);
      s << line << std::string(static_cast<size_t>(share / 2.5 + 0.5), '#') << "\n";
    }
  };
  table("interaction modes (focal-neighbour pairs)", modes);
  table("layouts (scenes)", layouts);
  table("rare behaviours (scenes)", rare);
  int rare_scenes = 0;
  for (const auto& [k, n] : rare) rare_scenes += k == "none" ? 0 : n;
  char line[160];
  std::snprintf(line, sizeof line, "rare-behaviour scenes: %d (%.1f%%); collisions flagged: %d (requested %d)\n",
                rare_scenes, num_scenes ? 100.0 * rare_scenes / num_scenes : 0.0, collisions, collisions_requested);
  s << line;
  return s.str();
}

std::vector<SceneCounts> LayoutQuotas(const GenerateOptions& o) {
  const int layouts = static_cast<int>(o.layouts.size());
  std::vector<SceneCounts> quotas(static_cast<size_t>(layouts));
  auto rounded = [](double share, int n) { return static_cast<int>(std::lround(share * n)); };
  for (int i = 0, before = 0; i < layouts; ++i) {
    const int n = o.num_scenes / layouts + (i < o.num_scenes % layouts ? 1 : 0), after = before + n;
    const int rare = rounded(o.rare_share, after) - rounded(o.rare_share, before);
    const int collision = std::min(rare, rounded(o.collision_share, after) - rounded(o.collision_share, before));
    quotas[static_cast<size_t>(i)] = {collision, rare - collision, n - rare};
    before = after;
  }
  return quotas;
}

int MaxTasks(const GenerateOptions& options) { return 20 * options.num_scenes + 100; }

namespace {

// Tasks simulated on a pool of worker threads, at most 3 per thread ahead of the task the
// selection reads; tasks of layouts whose quota is filled are not simulated.
class PoolSource : public TaskSource {
 public:
  PoolSource(const GenerateOptions& options, int threads)
      : options_(options), threads_(threads), max_tasks_(MaxTasks(options)), layout_full_(options.layouts.size(), 0) {
    // Layouts with no quota are full from the start: the workers must not simulate their tasks.
    const std::vector<SceneCounts> quotas = LayoutQuotas(options);
    for (size_t i = 0; i < quotas.size() && i < layout_full_.size(); ++i) layout_full_[i] = quotas[i].Total() == 0;
    for (int i = 0; i < threads; ++i) pool_.emplace_back([this] { Work(); });
  }
  ~PoolSource() override {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    cv_.notify_all();
    for (auto& t : pool_) t.join();
  }

  TaskCandidates Get(int k) override {
    Outcome outcome;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      reading_ = k;  // the tasks before k are done with (read or skipped): the window moves on
      done_.erase(done_.begin(), done_.lower_bound(k));
      cv_.notify_all();
      cv_.wait(lock, [&] { return done_.count(k) > 0; });
      outcome = std::move(done_[k]);
      done_.erase(k);
      reading_ = k + 1;
    }
    cv_.notify_all();
    if (outcome.error) std::rethrow_exception(outcome.error);
    COGDRIVE_CHECK(!outcome.skipped, "the selection asked for a task of a filled layout");
    return std::move(outcome.task);
  }

  void LayoutFilled(int slot) override {
    std::lock_guard<std::mutex> lock(mutex_);
    layout_full_[static_cast<size_t>(slot)] = 1;
  }

 private:
  struct Outcome {
    TaskCandidates task;
    std::exception_ptr error;
    bool skipped = false;  // its layout's quota was already filled: not simulated
  };

  void Work() {
    for (;;) {
      int k;
      bool skip;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        cv_.wait(lock, [&] { return stop_ || next_task_ - reading_ < 3 * threads_; });
        if (stop_ || next_task_ >= max_tasks_) return;
        k = next_task_++;
        skip = layout_full_[static_cast<size_t>(k) % layout_full_.size()];
      }
      Outcome outcome;
      outcome.skipped = skip;
      try {
        if (!skip) outcome.task.scenes = RunTask(options_, k, &outcome.task.stats);
      } catch (...) {
        outcome.error = std::current_exception();
      }
      std::lock_guard<std::mutex> lock(mutex_);
      done_.emplace(k, std::move(outcome));
      cv_.notify_all();
    }
  }

  const GenerateOptions& options_;
  const int threads_, max_tasks_;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::map<int, Outcome> done_;
  std::vector<char> layout_full_;
  int next_task_ = 0, reading_ = 0;
  bool stop_ = false;
  std::vector<std::thread> pool_;  // last: started once the state above exists
};

}  // namespace

GenerateSummary Generate(const GenerateOptions& options, std::ostream* progress) {
  std::string why;
  if (!options.IsValid(&why)) throw ConfigError("generate", why);
  if (options.parts > 1) throw ConfigError("parts", "a split run: run each part with GeneratePart, then MergeParts");
  CheckTools(options);
  const auto t0 = std::chrono::steady_clock::now();
  fs::create_directories(options.out_dir);
  const int threads = WorkerThreads(options);
  GenerateSummary summary;
  {
    PoolSource pool(options, threads);
    summary = SelectInTaskOrder(options, pool, progress);
  }
  std::error_code ec;
  if (options.work_dir.empty() && !options.keep_work) fs::remove_all(options.out_dir + "/.work", ec);
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return summary;
}

}  // namespace cogdrive::generate
