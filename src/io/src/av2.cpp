// Argoverse 2 scenario (parquet) and map (JSON) reader. Field meanings follow the official
// av2 API (av2/datasets/motion_forecasting/scenario_serialization.py, av2/map/map_api.py).
#include "cogdrive/io/av2.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <unordered_map>

#include <nlohmann/json.hpp>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"
#include "cogdrive/io/parquet.h"

namespace cogdrive::io {

namespace fs = std::filesystem;
using nlohmann::json;

// ---------------------------------------------------------------------------------------
// Map JSON

namespace {

class JsonFields {
 public:
  explicit JsonFields(const std::string& file) : file_(file) {}

  [[noreturn]] void Fail(const std::string& field, const std::string& detail) const {
    throw InputError(file_, field, detail);
  }
  const json& Member(const json& obj, const char* key, const std::string& where) const {
    auto it = obj.find(key);
    if (it == obj.end()) Fail(where + "." + key, "missing");
    return *it;
  }
  const json& Object(const json& j, const std::string& where) const {
    if (!j.is_object()) Fail(where, std::string("expected an object, got ") + j.type_name());
    return j;
  }
  double Number(const json& j, const std::string& where) const {
    if (!j.is_number()) Fail(where, std::string("expected a number, got ") + j.type_name());
    const double v = j.get<double>();
    if (!std::isfinite(v)) Fail(where, "expected a finite number");
    return v;
  }
  int64_t Id(const json& j, const std::string& where) const {
    if (j.is_number_integer()) return j.get<int64_t>();
    if (j.is_string()) {  // some writers store ids as strings
      const std::string& s = j.get_ref<const std::string&>();
      try {
        size_t used = 0;
        const int64_t v = std::stoll(s, &used);
        if (used == s.size()) return v;
      } catch (const std::exception&) {
      }
    }
    Fail(where, std::string("expected an integer id, got ") + j.dump());
  }
  std::optional<int64_t> OptionalId(const json& obj, const char* key, const std::string& where) const {
    auto it = obj.find(key);
    if (it == obj.end() || it->is_null()) return std::nullopt;
    return Id(*it, where + "." + key);
  }
  std::vector<int64_t> IdList(const json& obj, const char* key, const std::string& where) const {
    std::vector<int64_t> ids;
    auto it = obj.find(key);
    if (it == obj.end() || it->is_null()) return ids;
    if (!it->is_array()) Fail(where + "." + key, "expected a list of ids");
    for (size_t i = 0; i < it->size(); ++i)
      ids.push_back(Id((*it)[i], where + "." + key + "[" + std::to_string(i) + "]"));
    return ids;
  }
  std::string String(const json& j, const std::string& where) const {
    if (!j.is_string()) Fail(where, std::string("expected a string, got ") + j.type_name());
    return j.get<std::string>();
  }
  Polyline Points(const json& j, const std::string& where, size_t min_points) const {
    if (!j.is_array()) Fail(where, std::string("expected a list of points, got ") + j.type_name());
    if (j.size() < min_points)
      Fail(where, "expected at least " + std::to_string(min_points) + " points, got " +
                      std::to_string(j.size()));
    Polyline line;
    line.reserve(j.size());
    for (size_t i = 0; i < j.size(); ++i) {
      const std::string at = where + "[" + std::to_string(i) + "]";
      const json& p = Object(j[i], at);
      line.push_back({Number(Member(p, "x", at), at + ".x"), Number(Member(p, "y", at), at + ".y")});
    }
    return line;
  }

 private:
  const std::string& file_;
};

LaneType ParseLaneType(const JsonFields& f, const std::string& name, const std::string& where) {
  if (name == "VEHICLE") return LaneType::kVehicle;
  if (name == "BIKE") return LaneType::kBike;
  if (name == "BUS") return LaneType::kBus;
  f.Fail(where, "unknown lane type '" + name + "' (expected VEHICLE, BIKE or BUS)");
}

}  // namespace

std::shared_ptr<Map> ReadAv2Map(const std::string& json_path, const Av2ReadOptions& options) {
  const std::string text = ReadFileText(json_path);
  json root;
  try {
    root = json::parse(text);
  } catch (const json::exception& e) {  // syntax errors, number overflow, bad UTF-8
    throw InputError(json_path, "", std::string("invalid JSON: ") + e.what());
  }
  JsonFields f(json_path);
  f.Object(root, "top level");
  auto map = std::make_shared<Map>();

  const json& lanes = f.Object(f.Member(root, "lane_segments", ""), "lane_segments");
  map->lane_segments.reserve(lanes.size());
  for (auto it = lanes.begin(); it != lanes.end(); ++it) {
    const std::string where = "lane_segments." + it.key();
    const json& j = f.Object(*it, where);
    LaneSegment lane;
    lane.id = f.Id(f.Member(j, "id", where), where + ".id");
    const json& is_intersection = f.Member(j, "is_intersection", where);
    if (!is_intersection.is_boolean()) f.Fail(where + ".is_intersection", "expected true or false");
    lane.is_intersection = is_intersection.get<bool>();
    lane.lane_type = ParseLaneType(
        f, f.String(f.Member(j, "lane_type", where), where + ".lane_type"), where + ".lane_type");
    lane.left_boundary =
        f.Points(f.Member(j, "left_lane_boundary", where), where + ".left_lane_boundary", 2);
    lane.right_boundary =
        f.Points(f.Member(j, "right_lane_boundary", where), where + ".right_lane_boundary", 2);
    if (auto m = j.find("left_lane_mark_type"); m != j.end() && !m->is_null())
      lane.left_mark_type = f.String(*m, where + ".left_lane_mark_type");
    if (auto m = j.find("right_lane_mark_type"); m != j.end() && !m->is_null())
      lane.right_mark_type = f.String(*m, where + ".right_lane_mark_type");
    lane.predecessors = f.IdList(j, "predecessors", where);
    lane.successors = f.IdList(j, "successors", where);
    lane.left_neighbor = f.OptionalId(j, "left_neighbor_id", where);
    lane.right_neighbor = f.OptionalId(j, "right_neighbor_id", where);
    // As the official API: the centreline is derived from the boundaries, never read.
    lane.centerline = MidpointLine(lane.left_boundary, lane.right_boundary, options.centerline_points);
    map->lane_segments.push_back(std::move(lane));
  }
  if (map->lane_segments.empty()) f.Fail("lane_segments", "empty map: no lane segments");

  if (auto c = root.find("pedestrian_crossings"); c != root.end() && !c->is_null()) {
    f.Object(*c, "pedestrian_crossings");
    for (auto it = c->begin(); it != c->end(); ++it) {
      const std::string where = "pedestrian_crossings." + it.key();
      const json& j = f.Object(*it, where);
      Crossing crossing;
      crossing.id = f.Id(f.Member(j, "id", where), where + ".id");
      const Polyline e1 = f.Points(f.Member(j, "edge1", where), where + ".edge1", 2);
      const Polyline e2 = f.Points(f.Member(j, "edge2", where), where + ".edge2", 2);
      crossing.edge1[0] = e1.front();
      crossing.edge1[1] = e1.back();
      crossing.edge2[0] = e2.front();
      crossing.edge2[1] = e2.back();
      map->crossings.push_back(crossing);
    }
  }
  if (auto d = root.find("drivable_areas"); d != root.end() && !d->is_null()) {
    f.Object(*d, "drivable_areas");
    for (auto it = d->begin(); it != d->end(); ++it) {
      const std::string where = "drivable_areas." + it.key();
      const json& j = f.Object(*it, where);
      DrivableArea area;
      area.id = f.Id(f.Member(j, "id", where), where + ".id");
      area.boundary = f.Points(f.Member(j, "area_boundary", where), where + ".area_boundary", 3);
      map->drivable_areas.push_back(std::move(area));
    }
  }
  return map;
}

std::string FindAv2MapFor(const std::string& parquet_path) {
  const fs::path p(parquet_path);
  const fs::path dir = p.has_parent_path() ? p.parent_path() : fs::path(".");
  std::string stem = p.stem().string();
  const std::string prefix = "scenario_";
  if (stem.rfind(prefix, 0) == 0) {
    const fs::path candidate = dir / ("log_map_archive_" + stem.substr(prefix.size()) + ".json");
    if (fs::exists(candidate)) return candidate.string();
  }
  std::vector<std::string> found;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("log_map_archive_", 0) == 0 && entry.path().extension() == ".json")
      found.push_back(entry.path().string());
  }
  if (found.size() == 1) return found[0];
  throw InputError(parquet_path, "map",
                   found.empty() ? "no log_map_archive_*.json beside the scenario"
                                 : "several log_map_archive_*.json beside the scenario and none "
                                   "matches its id");
}

// ---------------------------------------------------------------------------------------
// Scenario parquet

namespace {

struct Av2Columns {
  parquet::Column track_id, object_type, object_category, timestep, x, y, heading, vx, vy,
      observed, scenario_id, focal_track_id, city, num_timestamps, start_ts, end_ts;
};

void RequireValid(const std::string& file, const parquet::Column& c, int64_t row) {
  if (!c.valid[row])
    throw InputError(file, "column " + c.name, "null at row " + std::to_string(row));
}

// Numeric value of an integer or floating column.
double NumberAt(const parquet::Column& c, int64_t row) {
  return c.type == parquet::PhysicalType::kFloat || c.type == parquet::PhysicalType::kDouble
             ? c.doubles[row]
             : static_cast<double>(c.ints[row]);
}

}  // namespace

Scenario ReadAv2Scenario(const std::string& path, const Av2ReadOptions& options) {
  std::string parquet_path = path;
  if (fs::is_directory(path)) {
    std::vector<std::string> found;
    for (const auto& entry : fs::directory_iterator(path)) {
      const std::string name = entry.path().filename().string();
      if (name.rfind("scenario_", 0) == 0 && entry.path().extension() == ".parquet")
        found.push_back(entry.path().string());
    }
    if (found.size() != 1)
      throw InputError(path, "", "expected one scenario_*.parquet in the folder, found " +
                                     std::to_string(found.size()));
    parquet_path = found[0];
  }
  const std::string& file = parquet_path;
  parquet::Reader reader(parquet_path);
  using PT = parquet::PhysicalType;
  auto read = [&](const char* name) { return reader.ReadColumn(name); };
  Av2Columns c{read("track_id"),       read("object_type"),    read("object_category"),
               read("timestep"),       read("position_x"),     read("position_y"),
               read("heading"),        read("velocity_x"),     read("velocity_y"),
               {},                     read("scenario_id"),    read("focal_track_id"),
               read("city"),           read("num_timestamps"), {},
               {}};
  const bool has_observed = reader.HasColumn("observed");
  if (has_observed) c.observed = read("observed");
  const bool has_times = reader.HasColumn("start_timestamp") && reader.HasColumn("end_timestamp");
  if (has_times) {
    c.start_ts = read("start_timestamp");
    c.end_ts = read("end_timestamp");
  }
  for (const auto* s : {&c.track_id, &c.object_type, &c.scenario_id, &c.focal_track_id, &c.city})
    parquet::RequireType(file, *s, /*list=*/false, {PT::kByteArray}, "BYTE_ARRAY (string)");
  for (const auto* s : {&c.object_category, &c.timestep, &c.num_timestamps})
    parquet::RequireType(file, *s, /*list=*/false, {PT::kInt32, PT::kInt64}, "an integer column");
  for (const auto* s : {&c.x, &c.y, &c.heading, &c.vx, &c.vy})
    parquet::RequireType(file, *s, /*list=*/false, {PT::kFloat, PT::kDouble}, "a floating-point column");
  if (has_observed) parquet::RequireType(file, c.observed, /*list=*/false, {PT::kBoolean}, "BOOLEAN");
  if (has_times)
    for (const auto* s : {&c.start_ts, &c.end_ts})
      parquet::RequireType(file, *s, /*list=*/false, {PT::kFloat, PT::kDouble, PT::kInt64}, "a timestamp column");

  const int64_t rows = reader.num_rows();
  if (rows == 0) throw InputError(file, "", "no rows");

  Scenario s;
  s.source = "av2";
  s.source_path = file;
  RequireValid(file, c.scenario_id, 0);
  RequireValid(file, c.focal_track_id, 0);
  RequireValid(file, c.city, 0);
  RequireValid(file, c.num_timestamps, 0);
  s.id = c.scenario_id.strings[0];
  s.focal_track_id = c.focal_track_id.strings[0];
  s.city = c.city.strings[0];
  const int64_t num_timestamps = c.num_timestamps.ints[0];
  if (num_timestamps <= 0 || num_timestamps > 100000)
    throw InputError(file, "column num_timestamps",
                     "expected a positive step count, got " + std::to_string(num_timestamps));
  s.num_timesteps = static_cast<int>(num_timestamps);
  s.dt_s = 0.1;
  if (has_times) {
    RequireValid(file, c.start_ts, 0);
    RequireValid(file, c.end_ts, 0);
    const double t0 = NumberAt(c.start_ts, 0), t1 = NumberAt(c.end_ts, 0);
    if (!std::isfinite(t0) || !std::isfinite(t1) || t1 < t0)
      throw InputError(file, "column end_timestamp", "expected end >= start, finite");
    s.timestamps_ns.resize(s.num_timesteps);
    // np.linspace(start, end, num, dtype=int) as the official loader does: start + i * step,
    // the last value exactly `end`, truncated to integers.
    const double step = s.num_timesteps > 1 ? (t1 - t0) / (s.num_timesteps - 1) : 0.0;
    for (int t = 0; t < s.num_timesteps; ++t)
      s.timestamps_ns[t] = static_cast<int64_t>(t + 1 == s.num_timesteps ? t1 : t0 + t * step);
    if (s.num_timesteps > 1 && t1 > t0) s.dt_s = (t1 - t0) * 1e-9 / (s.num_timesteps - 1);
  }

  std::unordered_map<std::string, int> track_index;
  int max_observed_step = -1, min_unobserved_step = s.num_timesteps;
  for (int64_t r = 0; r < rows; ++r) {
    for (const auto* col : {&c.track_id, &c.object_type, &c.object_category, &c.timestep, &c.x,
                            &c.y, &c.heading, &c.vx, &c.vy})
      RequireValid(file, *col, r);
    if (c.scenario_id.valid[r] && c.scenario_id.strings[r] != s.id)
      throw InputError(file, "column scenario_id",
                       "rows name two scenarios ('" + s.id + "', '" + c.scenario_id.strings[r] + "')");
    const int64_t t = c.timestep.ints[r];
    if (t < 0 || t >= s.num_timesteps)
      throw InputError(file, "column timestep",
                       "value " + std::to_string(t) + " at row " + std::to_string(r) +
                           " outside [0, " + std::to_string(s.num_timesteps) + ")");
    const std::string& id = c.track_id.strings[r];
    auto [it, inserted] = track_index.try_emplace(id, static_cast<int>(s.tracks.size()));
    if (inserted) {
      Track track;
      track.id = id;
      const auto type = ParseObjectType(c.object_type.strings[r]);
      if (!type)
        throw InputError(file, "column object_type",
                         "unknown value '" + c.object_type.strings[r] + "' at row " +
                             std::to_string(r));
      track.type = *type;
      const int64_t cat = c.object_category.ints[r];
      if (cat < 0 || cat > 3)
        throw InputError(file, "column object_category",
                         "value " + std::to_string(cat) + " at row " + std::to_string(r) +
                             " outside 0..3");
      track.category = static_cast<TrackCategory>(cat);
      track.states.resize(s.num_timesteps);
      s.tracks.push_back(std::move(track));
    }
    AgentState& st = s.tracks[it->second].states[t];
    if (st.valid)
      throw InputError(file, "column timestep",
                       "track '" + id + "' has two rows for step " + std::to_string(t));
    st.valid = true;
    st.x = NumberAt(c.x, r);
    st.y = NumberAt(c.y, r);
    st.heading = NumberAt(c.heading, r);
    st.vx = NumberAt(c.vx, r);
    st.vy = NumberAt(c.vy, r);
    for (const auto* col : {&c.x, &c.y, &c.heading, &c.vx, &c.vy})
      if (!std::isfinite(NumberAt(*col, r)))
        throw InputError(file, "column " + col->name,
                         "non-finite value at row " + std::to_string(r));
    if (has_observed && c.observed.valid[r]) {
      if (c.observed.ints[r]) max_observed_step = std::max<int>(max_observed_step, t);
      else min_unobserved_step = std::min<int>(min_unobserved_step, t);
    }
  }
  if (has_observed) {
    if (max_observed_step < 0) throw InputError(file, "column observed", "no observed step");
    if (max_observed_step >= min_unobserved_step)
      throw InputError(file, "column observed",
                       "observed steps are not a prefix of the timeline (step " +
                           std::to_string(min_unobserved_step) + " unobserved, step " +
                           std::to_string(max_observed_step) + " observed)");
    s.num_observed = max_observed_step + 1;
  } else {
    s.num_observed = std::min(50, s.num_timesteps);  // the AV2 protocol: 5 s at 10 Hz
  }
  if (s.FindTrack("AV")) s.ego_track_id = "AV";
  if (!s.FindTrack(s.focal_track_id))
    throw InputError(file, "column focal_track_id",
                     "focal track '" + s.focal_track_id + "' has no rows");

  if (options.load_map) s.map = ReadAv2Map(FindAv2MapFor(parquet_path), options);
  ValidateScenario(s);
  return s;
}

}  // namespace cogdrive::io
