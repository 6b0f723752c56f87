// Argoverse 2 reader against the real files in ../shared/data. Expected values come from
// independent references: map facts from Python's json module over the same files, parquet
// facts from an independent pure-Python decoder (see the comments at each table).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"
#include "cogdrive/io/av2.h"
#include "cogdrive/io/dataset.h"
#include "cogdrive/io/parquet_writer.h"
#include "cogdrive/map/lane_graph.h"
#include "cogdrive/map/polyline.h"
#include "test_data.h"

namespace cogdrive::io {
namespace {

using cogdrive::testing::Av2Dir;
using cogdrive::testing::Av2MapJson;
using cogdrive::testing::Av2Parquet;

struct MapFacts {
  const char* id;
  size_t lanes, crossings, areas, intersection_lanes, bike_lanes;
  int64_t first_lane_id;  // smallest id (as text, the json key order)
  double first_left_x, first_left_y;
  std::vector<int64_t> first_successors;
};
// From python3: json.load(...) and counting lane_segments / pedestrian_crossings /
// drivable_areas, is_intersection and lane_type == "BIKE"; the lane with the smallest key.
const MapFacts kMapFacts[] = {
    {"08a8b0c9-f93f-4ade-bcaa-e5348aeca381", 18, 4, 2, 9, 0, 358024344, 7196.94, 353.17, {358024179}},
    {"24520ce8-038f-4e5e-a455-8c06877504ab", 55, 4, 3, 19, 0, 218237665, 6564.97, 959.57, {}},
    {"624a047f-598b-4d2f-ba4b-27e6699896dc", 48, 4, 3, 16, 29, 268096535, -420.0, 1167.45,
     {268096259, 268096274}},
    {"f4eaa49a-74a1-4829-81b2-052a650878c3", 32, 5, 3, 15, 9, 364752936, 3004.84, 1540.52, {364752950}},
};

TEST(Av2Map, CountsAndFirstLaneMatchTheJson) {
  for (const auto& f : kMapFacts) {
    SCOPED_TRACE(f.id);
    const auto map = ReadAv2Map(Av2MapJson(f.id));
    EXPECT_EQ(map->lane_segments.size(), f.lanes);
    EXPECT_EQ(map->crossings.size(), f.crossings);
    EXPECT_EQ(map->drivable_areas.size(), f.areas);
    size_t inter = 0, bike = 0;
    for (const auto& l : map->lane_segments) {
      inter += l.is_intersection;
      bike += l.lane_type == LaneType::kBike;
      EXPECT_EQ(l.centerline.size(), 10u);  // official NUM_CENTERLINE_INTERP_PTS
    }
    EXPECT_EQ(inter, f.intersection_lanes);
    EXPECT_EQ(bike, f.bike_lanes);
    const LaneSegment* first = nullptr;
    for (const auto& l : map->lane_segments)
      if (l.id == f.first_lane_id) first = &l;
    ASSERT_NE(first, nullptr);
    EXPECT_DOUBLE_EQ(first->left_boundary.front().x, f.first_left_x);
    EXPECT_DOUBLE_EQ(first->left_boundary.front().y, f.first_left_y);
    EXPECT_EQ(first->successors, f.first_successors);
  }
}

TEST(Av2Map, DerivedCentrelineAgreesWithTheFilesCentreline) {
  // These files also carry a `centerline` (which the reader ignores, as the official API
  // does). The derived midpoint line must lie on it: check every derived point is within
  // 0.3 m of the file's polyline, read here with a regex, independently of the reader.
  const auto& f = kMapFacts[1];
  const std::string text = ReadFileText(Av2MapJson(f.id));
  const auto map = ReadAv2Map(Av2MapJson(f.id));
  const LaneGraph graph(map);
  const LaneSegment* lane = graph.Find(f.first_lane_id);
  ASSERT_NE(lane, nullptr);
  const std::string key = "\"" + std::to_string(f.first_lane_id) + "\": {\"centerline\": [";
  const size_t at = text.find(key);
  ASSERT_NE(at, std::string::npos);
  const std::string block = text.substr(at + key.size(), text.find(']', at) - at - key.size());
  std::regex point(R"(\"x\": (-?[0-9.]+), \"y\": (-?[0-9.]+))");
  Polyline file_centerline;
  for (std::sregex_iterator it(block.begin(), block.end(), point), end; it != end; ++it)
    file_centerline.push_back({std::stod((*it)[1]), std::stod((*it)[2])});
  ASSERT_GE(file_centerline.size(), 2u);
  for (const Vec2& p : lane->centerline) EXPECT_LT(Project(file_centerline, p).distance, 0.3);
}

// Writes `text` as a map file in a temp folder and expects ReadAv2Map to throw an InputError
// whose message contains every fragment.
void ExpectMapError(const std::string& name, const std::string& text,
                    std::vector<std::string> fragments) {
  const std::string path = cogdrive::testing::TempDir("av2map_" + name) + "/map.json";
  WriteFileAtomic(path, text);
  try {
    ReadAv2Map(path);
    FAIL() << name << ": no error";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    for (const auto& frag : fragments) EXPECT_NE(msg.find(frag), std::string::npos) << msg;
  }
}

const char* kLane = R"({"id": 7, "is_intersection": false, "lane_type": "VEHICLE",
  "left_lane_boundary": [{"x": 0, "y": 2, "z": 0}, {"x": 10, "y": 2, "z": 0}],
  "right_lane_boundary": [{"x": 0, "y": -2, "z": 0}, {"x": 10, "y": -2, "z": 0}],
  "left_lane_mark_type": "NONE", "right_lane_mark_type": "NONE", "predecessors": [],
  "successors": [99], "left_neighbor_id": null, "right_neighbor_id": null})";

std::string MapWith(const std::string& lane) {
  return R"({"lane_segments": {"7": )" + lane +
         R"(}, "pedestrian_crossings": {}, "drivable_areas": {}})";
}

std::string Replace(std::string s, const std::string& from, const std::string& to) {
  const size_t at = s.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return s.replace(at, from.size(), to);
}

TEST(Av2Map, MinimalMapWithDanglingSuccessorReads) {
  const std::string path = cogdrive::testing::TempDir("av2map_ok") + "/map.json";
  WriteFileAtomic(path, MapWith(kLane));
  const auto map = ReadAv2Map(path);
  ASSERT_EQ(map->lane_segments.size(), 1u);
  EXPECT_EQ(map->lane_segments[0].successors, std::vector<int64_t>{99});  // tolerated
  EXPECT_NEAR(map->lane_segments[0].centerline[4].y, 0.0, 1e-12);
  EXPECT_TRUE(LaneGraph(map).Successors(7).empty());
}

TEST(Av2Map, BadInputNamesFileAndField) {
  ExpectMapError("truncated", MapWith(kLane).substr(0, 120), {"invalid JSON"});
  ExpectMapError("empty", R"({"lane_segments": {}})", {"lane_segments", "empty map"});
  ExpectMapError("nolanes", R"({"drivable_areas": {}})", {"lane_segments", "missing"});
  ExpectMapError("xtype", MapWith(Replace(kLane, R"("x": 10, "y": 2)", R"("x": "10", "y": 2)")),
                 {"lane_segments.7.left_lane_boundary[1].x", "expected a number"});
  ExpectMapError("inf", MapWith(Replace(kLane, R"("x": 10, "y": 2)", R"("x": 1e999, "y": 2)")),
                 {"invalid JSON", "overflow"});
  ExpectMapError("lanetype", MapWith(Replace(kLane, "VEHICLE", "HOVERCRAFT")),
                 {"lane_type", "HOVERCRAFT"});
  ExpectMapError("succ", MapWith(Replace(kLane, "[99]", R"(["x"])")),
                 {"successors[0]", "integer id"});
  ExpectMapError("onepoint",
                 MapWith(Replace(kLane, R"(, {"x": 10, "y": -2, "z": 0})", "")),
                 {"right_lane_boundary", "at least 2 points"});
  ExpectMapError("nointer", MapWith(Replace(kLane, R"("is_intersection": false, )", "")),
                 {"is_intersection", "missing"});
}

// Scenario facts from an independent pure-Python Parquet decoder (own Thrift, snappy and
// RLE decoders; not derived from the C++ reader): rows, distinct tracks, types per track,
// the first row and the focal track's first row.
struct ScenarioFacts {
  const char* id;
  const char* city;
  const char* focal;
  ObjectType focal_type;
  int rows;
  size_t tracks;
  std::map<std::string, int> types;
  const char* first_track;
  int first_step;
  double first_x, first_y, first_heading;
  double focal_x0, focal_y0;  // focal track at step 0
  double start_ns, end_ns;  // as stored: integer nanoseconds in a DOUBLE column
};
const ScenarioFacts kScenarioFacts[] = {
    {"24520ce8-038f-4e5e-a455-8c06877504ab", "miami", "71783", ObjectType::kPedestrian, 5864, 100,
     {{"vehicle", 62}, {"pedestrian", 24}, {"static", 6}, {"riderless_bicycle", 3}, {"background", 5}},
     "70890", 0, 6466.725429741225, 979.0884294045617, 2.9798322636812267, 6538.694136035225,
     967.9563793632061, 3.15973981710144e+17, 3.15973992610144e+17},
    {"f4eaa49a-74a1-4829-81b2-052a650878c3", "washington-dc", "199535", ObjectType::kVehicle, 6067,
     110, {{"vehicle", 97}, {"static", 8}, {"background", 1}, {"cyclist", 3}, {"pedestrian", 1}},
     "199211", 2, 3027.145744884735, 1524.173087132171, -0.034054572635725214, 3064.450169934973,
     1541.3155474299497, 3.159881244598875e+17, 3.159881353598875e+17},
    {"08a8b0c9-f93f-4ade-bcaa-e5348aeca381", "pittsburgh", "69918", ObjectType::kPedestrian, 2000,
     43, {{"vehicle", 39}, {"pedestrian", 3}, {"static", 1}}, "69651", 1, 7104.124641236991,
     406.7748349295321, -0.5336686380299717, 7204.187393979642, 339.8587383350622,
     3.159784988598375e+17, 3.159785097598375e+17},
    {"624a047f-598b-4d2f-ba4b-27e6699896dc", "austin", "29782", ObjectType::kVehicle, 3327, 70,
     {{"unknown", 1}, {"vehicle", 35}, {"static", 9}, {"pedestrian", 16}, {"background", 9}},
     "29583", 1, -424.9461709369522, 1164.1222007429442, -1.6727943099455838, -465.7227274265895,
     1168.1996037920119, 3.159680757098635e+17, 3.159680866098635e+17},
};

TEST(Av2Scenario, MatchesIndependentlyDecodedFacts) {
  for (const auto& f : kScenarioFacts) {
    SCOPED_TRACE(f.id);
    const Scenario s = ReadAv2Scenario(Av2Dir(f.id));  // the folder form
    EXPECT_EQ(s.id, f.id);
    EXPECT_EQ(s.city, f.city);
    EXPECT_EQ(s.source, "av2");
    EXPECT_EQ(s.focal_track_id, f.focal);
    EXPECT_EQ(s.ego_track_id, "AV");
    EXPECT_EQ(s.num_timesteps, 110);
    EXPECT_EQ(s.num_observed, 50);
    EXPECT_EQ(s.tracks.size(), f.tracks);
    int valid = 0;
    std::map<std::string, int> types;
    for (const auto& t : s.tracks) {
      valid += t.NumValid();
      ++types[ToString(t.type)];
    }
    EXPECT_EQ(valid, f.rows);
    EXPECT_EQ(types, f.types);
    // Rows are grouped by track, so the first track read is the first row's.
    const Track& first = s.tracks.front();
    EXPECT_EQ(first.id, f.first_track);
    EXPECT_EQ(first.FirstValid(), f.first_step);
    EXPECT_DOUBLE_EQ(first.states[f.first_step].x, f.first_x);
    EXPECT_DOUBLE_EQ(first.states[f.first_step].y, f.first_y);
    EXPECT_DOUBLE_EQ(first.states[f.first_step].heading, f.first_heading);
    const Track* focal = s.Focal();
    ASSERT_NE(focal, nullptr);
    EXPECT_EQ(focal->type, f.focal_type);
    EXPECT_EQ(focal->category, TrackCategory::kFocal);
    EXPECT_EQ(focal->NumValid(), 110);
    EXPECT_DOUBLE_EQ(focal->states[0].x, f.focal_x0);
    EXPECT_DOUBLE_EQ(focal->states[0].y, f.focal_y0);
    EXPECT_EQ(s.Ego()->NumValid(), 110);
    ASSERT_EQ(s.timestamps_ns.size(), 110u);
    EXPECT_EQ(s.timestamps_ns.front(), static_cast<int64_t>(f.start_ns));
    EXPECT_EQ(s.timestamps_ns.back(), static_cast<int64_t>(f.end_ns));
    EXPECT_NEAR(s.dt_s, 0.1, 1e-9);
    ASSERT_NE(s.map, nullptr);
    EXPECT_FALSE(s.map->Empty());
  }
}

TEST(Av2Scenario, FolderOfScenariosLoadsAllAndSkipsABadOne) {
  // A folder with the four real scenarios copied in plus one corrupt scenario: the four load,
  // the bad one is reported with its path, and strict mode stops on it.
  namespace fs = std::filesystem;
  const std::string root = cogdrive::testing::TempDir("av2folder");
  for (const auto& f : kScenarioFacts) fs::copy(Av2Dir(f.id), root + "/" + f.id);
  fs::create_directories(root + "/bad");
  const std::string bad = root + "/bad/scenario_bad.parquet";
  auto bytes = ReadFileBytes(Av2Parquet(kScenarioFacts[0].id));
  bytes.resize(bytes.size() / 2);
  WriteFileAtomic(bad, std::string(bytes.begin(), bytes.end()));
  fs::copy(Av2MapJson(kScenarioFacts[0].id), root + "/bad/log_map_archive_bad.json");
  LoadOptions options;
  std::set<std::string> ids;
  const LoadSummary summary = ForEachScene(root, options, [&](const Scenario& s) {
    ids.insert(s.id);
    return true;
  });
  EXPECT_EQ(summary.num_sources, 5);
  EXPECT_EQ(summary.num_scenes, 4);
  EXPECT_EQ(summary.num_skipped, 1);
  ASSERT_EQ(summary.problems.size(), 1u);
  EXPECT_EQ(summary.problems[0].path, bad);
  EXPECT_NE(summary.problems[0].message.find(bad), std::string::npos);
  EXPECT_EQ(ids.size(), 4u);
  options.strict = true;
  EXPECT_THROW(ForEachScene(root, options, [](const Scenario&) { return true; }), Error);
}

TEST(Av2Scenario, MissingMapAndMissingPathAreClearErrors) {
  namespace fs = std::filesystem;
  const std::string root = cogdrive::testing::TempDir("av2nomap");
  const std::string id = kScenarioFacts[2].id;
  fs::copy(Av2Parquet(id), root + "/scenario_" + id + ".parquet");
  try {
    ReadAv2Scenario(root);
    FAIL() << "no error without a map";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no log_map_archive_*.json"), std::string::npos);
  }
  Av2ReadOptions tracks_only;
  tracks_only.load_map = false;
  EXPECT_EQ(ReadAv2Scenario(root, tracks_only).map, nullptr);
  EXPECT_THROW(ListSceneSources(root + "/nothing_here"), InputError);
}

// A dataset laid out as a folder of links to scenario folders (issue 17): links are
// followed, a link loop and a second link to one folder are walked once.
// A scenario file whose position_x is a LIST<DOUBLE> (the reader decodes lists since the
// submission format) is refused by shape, not read row by row as if it were flat.
TEST(Av2Scenario, ListColumnWhereAFlatOneBelongsIsRefused) {
  using parquet::WriteColumn;
  const std::string dir = testing::TempDir("av2_list_column");
  const std::string path = dir + "/scenario_x.parquet";
  parquet::WriteFile(path, {WriteColumn::String("track_id", {"a", "a"}), WriteColumn::String("object_type", {"vehicle", "vehicle"}),
                            WriteColumn::Int64("object_category", {3, 3}), WriteColumn::Int64("timestep", {0, 1}),
                            WriteColumn::DoubleList("position_x", {{}, {}}), WriteColumn::Double("position_y", {0, 0}),
                            WriteColumn::Double("heading", {0, 0}), WriteColumn::Double("velocity_x", {0, 0}),
                            WriteColumn::Double("velocity_y", {0, 0}), WriteColumn::String("scenario_id", {"x", "x"}),
                            WriteColumn::String("focal_track_id", {"a", "a"}), WriteColumn::String("city", {"c", "c"}),
                            WriteColumn::Int64("num_timestamps", {2, 2})});
  try {
    ReadAv2Scenario(path);
    FAIL() << "a LIST column was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("column position_x: expected a floating-point column, got a LIST of DOUBLE"),
              std::string::npos) << e.what();
  }
}

TEST(Dataset, FollowsFolderSymlinksOnceAndSurvivesLoops) {
  namespace fs = std::filesystem;
  const std::string dir = cogdrive::testing::TempDir("dataset_links");
  fs::remove_all(dir);
  fs::create_directories(dir + "/sub");
  for (int i = 0; i < 4; ++i)
    fs::create_directory_symlink(cogdrive::testing::Av2Dir(cogdrive::testing::kAv2Ids[i]), dir + "/scene" + std::to_string(i));
  fs::create_directory_symlink(cogdrive::testing::Av2Dir(cogdrive::testing::kAv2Ids[0]), dir + "/sub/again");  // the same folder twice
  fs::create_directory_symlink(dir, dir + "/sub/loop");                                   // a loop
  fs::create_symlink(dir + "/nowhere", dir + "/broken");                                  // skipped
  const auto sources = ListSceneSources(dir);
  ASSERT_EQ(sources.size(), 4u);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(sources[i].path.rfind(dir + "/scene" + std::to_string(i) + "/", 0), 0u) << sources[i].path;
  int scenes = 0;
  const LoadSummary summary = ForEachScene(dir, {}, [&](const Scenario& s) {
    EXPECT_NE(s.map, nullptr) << s.id;  // the map beside the linked parquet
    ++scenes;
    return true;
  });
  EXPECT_EQ(scenes, 4);
  EXPECT_EQ(summary.num_skipped, 0);
}

}  // namespace
}  // namespace cogdrive::io
