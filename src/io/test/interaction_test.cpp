// Tests of the INTERACTION reader (tracks CSV + Lanelet2 OSM). Expected values come from the
// files' text (read by hand / awk), never from the reader's own output.
#include "cogdrive/io/interaction.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <sstream>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"
#include "test_data.h"

namespace cogdrive::io {
namespace {

namespace fs = std::filesystem;
using cogdrive::testing::InteractionCsv;
using cogdrive::testing::InteractionOsm;
using cogdrive::testing::TempDir;

constexpr double kProjTolM = 1e-3;  // lat/lon values in the OSM carry ~9 significant digits

void Write(const fs::path& path, const std::string& text) {
  fs::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary) << text;
}

// Runs `fn`, expects an InputError whose message contains every one of `parts`.
void ExpectInputError(const std::function<void()>& fn, const std::vector<std::string>& parts) {
  try {
    fn();
    ADD_FAILURE() << "no error thrown";
  } catch (const InputError& e) {
    for (const auto& part : parts)
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos)
          << "message '" << e.what() << "' lacks '" << part << "'";
  }
}

const LaneSegment& Lane(const Map& map, int64_t id) {
  for (const auto& lane : map.lane_segments)
    if (lane.id == id) return lane;
  throw std::runtime_error("no lane " + std::to_string(id));
}

const Track& TrackOf(const Scenario& s, const std::string& id) {
  const Track* t = s.FindTrack(id);
  if (!t) throw std::runtime_error("no track " + id);
  return *t;
}

// ---------------------------------------------------------------------------------------
// Lanelet2 map

// TestScenarioForScripts.osm (by hand: lat 0.00000903483 deg ~ 1 m north, lon 0.00000897435
// deg ~ 1 m east under UTM zone 31 from origin 0,0 — a Krueger-series evaluation gives
// 1.000000 m for both):
//
//   y=7  n5 ----- way 12 (road_border) ----- n6
//   y=4  n3 ----- way 11 (line_thin dashed) - n4      lanelet 21: left 11, right 12
//   y=1  n1 ----- way 10 (road_border) ----- n2      lanelet 20: left 11, right 10
//        x=1                                 x=101
// Lanelet 20 runs +x (left y=4 is left of +x). Lanelet 21's left (y=4) lies below its right
// (y=7), so by its roles it runs -x: both of its bounds get reversed.
TEST(InteractionMap, RealOsmHasTwoLaneletsAtKnownMetricCoordinates) {
  const auto map = ReadLanelet2Map(InteractionOsm());
  ASSERT_EQ(map->lane_segments.size(), 2u);
  const LaneSegment& a = Lane(*map, 20);
  const LaneSegment& b = Lane(*map, 21);

  ASSERT_EQ(a.left_boundary.size(), 2u);
  ASSERT_EQ(a.right_boundary.size(), 2u);
  EXPECT_NEAR(a.left_boundary[0].x, 1.0, kProjTolM);  // n3
  EXPECT_NEAR(a.left_boundary[0].y, 4.0, kProjTolM);
  EXPECT_NEAR(a.left_boundary[1].x, 101.0, kProjTolM);  // n4
  EXPECT_NEAR(a.left_boundary[1].y, 4.0, kProjTolM);
  EXPECT_NEAR(a.right_boundary[0].x, 1.0, kProjTolM);  // n1
  EXPECT_NEAR(a.right_boundary[0].y, 1.0, kProjTolM);
  EXPECT_NEAR(a.right_boundary[1].x, 101.0, kProjTolM);  // n2
  EXPECT_NEAR(a.right_boundary[1].y, 1.0, kProjTolM);

  ASSERT_EQ(b.left_boundary.size(), 2u);
  ASSERT_EQ(b.right_boundary.size(), 2u);
  EXPECT_NEAR(b.left_boundary[0].x, 101.0, kProjTolM);  // n4 first: reversed way 11
  EXPECT_NEAR(b.left_boundary[0].y, 4.0, kProjTolM);
  EXPECT_NEAR(b.left_boundary[1].x, 1.0, kProjTolM);     // n3
  EXPECT_NEAR(b.right_boundary[0].x, 101.0, kProjTolM);  // n6 first: reversed way 12
  EXPECT_NEAR(b.right_boundary[0].y, 7.0, kProjTolM);
  EXPECT_NEAR(b.right_boundary[1].x, 1.0, kProjTolM);  // n5
  EXPECT_NEAR(b.right_boundary[1].y, 7.0, kProjTolM);
}

TEST(InteractionMap, RealOsmBoundariesAlignedAndCentrelinesBetween) {
  const auto map = ReadLanelet2Map(InteractionOsm());
  for (const LaneSegment& lane : map->lane_segments) {
    SCOPED_TRACE(lane.id);
    ASSERT_EQ(lane.centerline.size(), 2u);  // max of the boundary point counts
    const Vec2 dir = lane.centerline.back() - lane.centerline.front();
    // Both bounds run with the centreline, the left one on its left, 3 m apart.
    EXPECT_GT(Dot(lane.left_boundary.back() - lane.left_boundary.front(), dir), 0);
    EXPECT_GT(Dot(lane.right_boundary.back() - lane.right_boundary.front(), dir), 0);
    EXPECT_GT(Cross(dir, lane.left_boundary.front() - lane.centerline.front()), 0);
    EXPECT_LT(Cross(dir, lane.right_boundary.front() - lane.centerline.front()), 0);
    EXPECT_NEAR(Distance(lane.left_boundary.front(), lane.right_boundary.front()), 3.0, kProjTolM);
    EXPECT_EQ(lane.lane_type, LaneType::kVehicle);   // subtype=road
    EXPECT_EQ(lane.left_mark_type, "DASHED_WHITE");  // way 11: line_thin dashed
    EXPECT_EQ(lane.right_mark_type, "NONE");         // ways 10, 12: road_border
    EXPECT_TRUE(lane.successors.empty());
    EXPECT_TRUE(lane.predecessors.empty());
    EXPECT_FALSE(lane.right_neighbor.has_value());
  }
  const LaneSegment& a = Lane(*map, 20);
  const LaneSegment& b = Lane(*map, 21);
  EXPECT_NEAR(a.centerline[0].x, 1.0, kProjTolM);
  EXPECT_NEAR(a.centerline[1].x, 101.0, kProjTolM);  // +x
  EXPECT_NEAR(a.centerline[0].y, 2.5, kProjTolM);
  EXPECT_NEAR(a.centerline[1].y, 2.5, kProjTolM);
  EXPECT_NEAR(b.centerline[0].x, 101.0, kProjTolM);  // -x
  EXPECT_NEAR(b.centerline[1].x, 1.0, kProjTolM);
  EXPECT_NEAR(b.centerline[0].y, 5.5, kProjTolM);
  // They share way 11 as their left bounds: opposite-direction neighbours.
  EXPECT_EQ(a.left_neighbor, std::optional<int64_t>(21));
  EXPECT_EQ(b.left_neighbor, std::optional<int64_t>(20));
  EXPECT_TRUE(map->crossings.empty());
  EXPECT_EQ(map->drivable_areas.size(), 2u);  // one polygon per lanelet
}

TEST(InteractionMap, CenterlinePointsOption) {
  InteractionReadOptions options;
  options.centerline_points = 5;
  const auto map = ReadLanelet2Map(InteractionOsm(), options);
  const Polyline& c = Lane(*map, 20).centerline;
  ASSERT_EQ(c.size(), 5u);
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(c[i].x, 1.0 + 25.0 * i, kProjTolM);
}

// A map with local_x/local_y on every node (lat/lon far away, so using them would show):
//
//   y=6  n7 --32a-- n8 --32b-- n9                 32: line_thin solid yellow
//   y=3  n4 --31a-- n5 --31b-- n6  n16(20.05,3)    31: line_thin solid_dashed
//   y=0  n1 --30a-- n2 --30b-- n3  n13(20.05,0)    30: curbstone
//        x=0        x=10       x=20      x=30: n17 (30,3), n14 (30,0)
// 100: left 31a, right 30a;  101: left 31b, right 30b (follows 100 by shared nodes);
// 102: left 32a, right 31a (left neighbour of 100, same direction);
// 103: left n16-n17, right n13-n14 (follows 101 within 0.1 m); 200: crosswalk.
std::string LocalMapXml() {
  std::ostringstream o;
  o << "<?xml version=\"1.0\"?>\n<osm version=\"0.6\">\n";
  const std::vector<std::tuple<int, double, double>> nodes = {
      {1, 0, 0},   {2, 10, 0},  {3, 20, 0},  {4, 0, 3},      {5, 10, 3},  {6, 20, 3},
      {7, 0, 6},   {8, 10, 6},  {9, 20, 6},  {13, 20.05, 0}, {14, 30, 0}, {16, 20.05, 3},
      {17, 30, 3}, {20, 5, -1}, {21, 5, -2}, {22, 6, -1},    {23, 6, -2}};
  for (auto [id, x, y] : nodes)
    o << "<node id=\"" << id << "\" lat=\"1.0\" lon=\"1.0\"><tag k=\"local_x\" v=\"" << x
      << "\"/><tag k=\"local_y\" v=\"" << y << "\"/></node>\n";
  auto way = [&](int id, std::vector<int> refs, std::string tags) {
    o << "<way id=\"" << id << "\">";
    for (int r : refs) o << "<nd ref=\"" << r << "\"/>";
    o << tags << "</way>\n";
  };
  const std::string curb = "<tag k=\"type\" v=\"curbstone\"/>";
  const std::string sd = "<tag k=\"type\" v=\"line_thin\"/><tag k=\"subtype\" v=\"solid_dashed\"/>";
  const std::string yellow =
      "<tag k=\"type\" v=\"line_thin\"/><tag k=\"subtype\" v=\"solid\"/>"
      "<tag k=\"color\" v=\"yellow\"/>";
  way(301, {1, 2}, curb);
  way(302, {2, 3}, curb);
  way(311, {4, 5}, sd);
  way(312, {5, 6}, sd);
  way(321, {7, 8}, yellow);
  way(322, {8, 9}, yellow);
  way(330, {13, 14}, curb);
  way(331, {16, 17}, sd);
  way(340, {20, 21}, "");
  way(341, {22, 23}, "");
  auto lanelet = [&](int id, int left, int right, const char* subtype) {
    o << "<relation id=\"" << id << "\"><member type=\"way\" ref=\"" << left
      << "\" role=\"left\"/><member type=\"way\" ref=\"" << right
      << "\" role=\"right\"/><tag k=\"type\" v=\"lanelet\"/><tag k=\"subtype\" v=\"" << subtype
      << "\"/></relation>\n";
  };
  lanelet(100, 311, 301, "road");
  lanelet(101, 312, 302, "road");
  lanelet(102, 321, 311, "bus_lane");
  lanelet(103, 331, 330, "bicycle_lane");
  lanelet(200, 340, 341, "crosswalk");
  o << "</osm>\n";
  return o.str();
}

TEST(InteractionMap, LocalCoordinatesSuccessorsNeighboursAndTypes) {
  const fs::path osm = fs::path(TempDir("interaction_local_map")) / "local.osm";
  Write(osm, LocalMapXml());
  const auto map = ReadLanelet2Map(osm.string());
  ASSERT_EQ(map->lane_segments.size(), 4u);  // the crosswalk is a crossing, not a lane
  const LaneSegment& l100 = Lane(*map, 100);
  EXPECT_DOUBLE_EQ(l100.left_boundary[0].x, 0.0);  // local_x, not the projected lat/lon
  EXPECT_DOUBLE_EQ(l100.left_boundary[0].y, 3.0);
  EXPECT_DOUBLE_EQ(l100.centerline[1].x, 10.0);
  EXPECT_DOUBLE_EQ(l100.centerline[1].y, 1.5);
  EXPECT_EQ(l100.successors, std::vector<int64_t>{101});
  EXPECT_EQ(Lane(*map, 101).predecessors, std::vector<int64_t>{100});
  EXPECT_EQ(Lane(*map, 101).successors, std::vector<int64_t>{103});  // 0.05 m gap
  EXPECT_EQ(Lane(*map, 103).predecessors, std::vector<int64_t>{101});
  EXPECT_EQ(l100.left_neighbor, std::optional<int64_t>(102));
  EXPECT_EQ(Lane(*map, 102).right_neighbor, std::optional<int64_t>(100));
  EXPECT_FALSE(Lane(*map, 101).left_neighbor.has_value());
  EXPECT_EQ(l100.left_mark_type, "SOLID_DASH_WHITE");
  EXPECT_EQ(l100.right_mark_type, "NONE");
  EXPECT_EQ(Lane(*map, 102).left_mark_type, "SOLID_YELLOW");
  EXPECT_EQ(l100.lane_type, LaneType::kVehicle);
  EXPECT_EQ(Lane(*map, 102).lane_type, LaneType::kBus);
  EXPECT_EQ(Lane(*map, 103).lane_type, LaneType::kBike);
  ASSERT_EQ(map->crossings.size(), 1u);
  EXPECT_EQ(map->crossings[0].id, 200);
}

TEST(InteractionMap, ReversedSolidDashedWaySwapsItsLines) {
  std::string xml = LocalMapXml();
  // Lanelet 100 with its left bound drawn backwards (n5 -> n4): aligned, so the solid line of
  // solid_dashed (left along the way) ends up on the right along the lane.
  xml.replace(xml.find("<way id=\"311\"><nd ref=\"4\"/><nd ref=\"5\"/>"),
              std::string("<way id=\"311\"><nd ref=\"4\"/><nd ref=\"5\"/>").size(),
              "<way id=\"311\"><nd ref=\"5\"/><nd ref=\"4\"/>");
  const fs::path osm = fs::path(TempDir("interaction_reversed_map")) / "reversed.osm";
  Write(osm, xml);
  const auto map = ReadLanelet2Map(osm.string());
  const LaneSegment& l100 = Lane(*map, 100);
  EXPECT_DOUBLE_EQ(l100.left_boundary[0].x, 0.0);  // re-aligned to +x
  EXPECT_EQ(l100.left_mark_type, "DASH_SOLID_WHITE");
}

TEST(InteractionMap, SpeedLimitsFromRegulatoryElementsAndTags) {
  // 100 references two speed_limit regulatory elements (50 km/h and 30 mph: the lower wins)
  // and also has a tag the elements override; 101 has only the tag (no unit: km/h); 102
  // references a sign code (unknown); 103 has nothing.
  auto with = [](std::string xml, int lanelet, const std::string& extra) {
    const std::string head = "<relation id=\"" + std::to_string(lanelet) + "\">";
    xml.replace(xml.find(head), head.size(), head + extra);
    return xml;
  };
  auto element = [](int id, const std::string& sign) {
    return "<relation id=\"" + std::to_string(id) +
           "\"><tag k=\"type\" v=\"regulatory_element\"/><tag k=\"subtype\" v=\"speed_limit\"/>"
           "<tag k=\"sign_type\" v=\"" + sign + "\"/></relation>\n";
  };
  auto ref = [](int id) {
    return "<member type=\"relation\" ref=\"" + std::to_string(id) + "\" role=\"regulatory_element\"/>";
  };
  std::string xml = LocalMapXml();
  xml = with(xml, 100, ref(900) + ref(901) + "<tag k=\"speed_limit\" v=\"100\"/>");
  xml = with(xml, 101, "<tag k=\"speed_limit\" v=\"36\"/>");
  xml = with(xml, 102, ref(902));
  xml.replace(xml.find("</osm>"), 6, element(900, "50 km/h") + element(901, "30 mph") +
                                         element(902, "de274-50") + "</osm>");
  const fs::path dir = TempDir("interaction_speed_limits");
  Write(dir / "limits.osm", xml);
  const auto map = ReadLanelet2Map((dir / "limits.osm").string());
  ASSERT_TRUE(Lane(*map, 100).speed_limit_mps.has_value());
  EXPECT_NEAR(*Lane(*map, 100).speed_limit_mps, 30 * 0.44704, 1e-12);  // 13.41 < 13.89
  ASSERT_TRUE(Lane(*map, 101).speed_limit_mps.has_value());
  EXPECT_NEAR(*Lane(*map, 101).speed_limit_mps, 10.0, 1e-12);
  EXPECT_FALSE(Lane(*map, 102).speed_limit_mps.has_value());
  EXPECT_FALSE(Lane(*map, 103).speed_limit_mps.has_value());

  std::string bad_unit = xml;
  bad_unit.replace(bad_unit.find("30 mph"), 6, "30 knots");
  Write(dir / "bad_unit.osm", bad_unit);
  ExpectInputError([&] { ReadLanelet2Map((dir / "bad_unit.osm").string()); },
                   {"bad_unit.osm", "relation 901 sign_type", "unknown speed unit 'knots'"});
  std::string bad_tag = xml;
  bad_tag.replace(bad_tag.find("v=\"36\""), 6, "v=\"0\"");
  Write(dir / "bad_tag.osm", bad_tag);
  ExpectInputError([&] { ReadLanelet2Map((dir / "bad_tag.osm").string()); },
                   {"bad_tag.osm", "relation 101 speed_limit", "positive speed"});
}

TEST(InteractionMap, MalformedOsmNamesFileAndProblem) {
  const std::string real = ReadFileText(InteractionOsm());
  const fs::path dir = TempDir("interaction_bad_osm");
  auto expect = [&](const std::string& name, const std::string& xml,
                    std::vector<std::string> parts) {
    SCOPED_TRACE(name);
    const std::string path = (dir / (name + ".osm")).string();
    Write(path, xml);
    parts.push_back(path);
    ExpectInputError([&] { ReadLanelet2Map(path); }, parts);
  };
  auto replaced = [&](const std::string& from, const std::string& to) {
    std::string s = real;
    s.replace(s.find(from), from.size(), to);
    return s;
  };
  expect("truncated", real.substr(0, real.size() / 2), {"xml", "byte offset"});
  expect("no_right", replaced("<member type=\"way\" ref=\"10\" role=\"right\" />", ""),
         {"relation 20", "right"});
  expect("unknown_way", replaced("ref=\"10\" role=\"right\"", "ref=\"99\" role=\"right\""),
         {"relation 20", "unknown way 99"});
  expect("unknown_node", replaced("<nd ref=\"2\" />", "<nd ref=\"77\" />"),
         {"way 10", "unknown node 77"});
  expect("nan_lat", replaced("lat=\"0.00000903483\"", "lat=\"nan\""), {"node 1", "lat", "finite"});
  expect("bad_lon", replaced("lon=\"0.00090640957\"", "lon=\"0.0009x\""),
         {"node 2", "lon", "number"});
  std::string no_lanelets = real.substr(0, real.find("<relation")) + "</osm>\n";
  expect("empty", no_lanelets, {"no lanelets"});
}

// ---------------------------------------------------------------------------------------
// Track CSV

// vehicle_tracks_000.csv, counted with awk: 170 rows; track 1 has 100 rows, frames 1..100,
// x = frame, y = 2.5, vx = 10, psi 0; track 2 has 70 rows, frames 31..100, x = 131 - frame,
// y = 5.5, vx = +10 although x decreases 1 m per 0.1 s (true vx = -10), psi 3.1415; all car,
// length 4, width 1.8, timestamp_ms = 100 * frame. Windows of 40 frames every 40: frames
// 1-40 and 41-80 (81-120 runs past frame 100).
TEST(InteractionTracks, RealCsvScenesValuesAndVelocityFix) {
  std::vector<std::string> warnings;
  const auto scenes = ReadInteractionTracks(InteractionCsv(), {}, &warnings);
  ASSERT_EQ(scenes.size(), 2u);
  const Scenario& s0 = scenes[0];
  EXPECT_EQ(s0.id, "TestScenarioForScripts_vehicle_tracks_000_0");
  EXPECT_EQ(scenes[1].id, "TestScenarioForScripts_vehicle_tracks_000_1");
  EXPECT_EQ(s0.source, "interaction");
  EXPECT_EQ(s0.city, "TestScenarioForScripts");
  EXPECT_EQ(s0.num_timesteps, 40);
  EXPECT_EQ(s0.num_observed, 10);
  EXPECT_DOUBLE_EQ(s0.dt_s, 0.1);
  ASSERT_EQ(s0.timestamps_ns.size(), 40u);
  EXPECT_EQ(s0.timestamps_ns[0], 100'000'000);     // frame 1, 100 ms
  EXPECT_EQ(s0.timestamps_ns[39], 4'000'000'000);  // frame 40
  EXPECT_EQ(scenes[1].timestamps_ns[0], 4'100'000'000);
  EXPECT_EQ(s0.focal_track_id, "1");
  EXPECT_EQ(s0.ego_track_id, "");
  ASSERT_TRUE(s0.map);
  EXPECT_EQ(s0.map.get(), scenes[1].map.get());  // loaded once, shared
  EXPECT_EQ(s0.map->lane_segments.size(), 2u);

  const Track& t1 = TrackOf(s0, "1");
  EXPECT_EQ(t1.category, TrackCategory::kFocal);
  EXPECT_EQ(t1.type, ObjectType::kVehicle);
  EXPECT_EQ(t1.NumValid(), 40);
  EXPECT_DOUBLE_EQ(t1.states[0].x, 1.0);  // first row: 1,1,100,car,1,2.5,10,0,0,4,1.8
  EXPECT_DOUBLE_EQ(t1.states[0].y, 2.5);
  EXPECT_DOUBLE_EQ(t1.states[0].vx, 10.0);  // agrees with positions: kept
  EXPECT_DOUBLE_EQ(t1.states[0].heading, 0.0);
  EXPECT_DOUBLE_EQ(*t1.length_m, 4.0);
  EXPECT_DOUBLE_EQ(*t1.width_m, 1.8);

  const Track& t2 = TrackOf(s0, "2");  // frames 31..40 = steps 30..39 only
  EXPECT_EQ(t2.category, TrackCategory::kUnscored);
  EXPECT_EQ(t2.NumValid(), 10);
  EXPECT_EQ(t2.FirstValid(), 30);
  EXPECT_DOUBLE_EQ(t2.states[30].x, 100.0);
  EXPECT_DOUBLE_EQ(t2.states[30].y, 5.5);
  EXPECT_NEAR(t2.states[30].vx, -10.0, 1e-9);  // corrected sign
  EXPECT_NEAR(t2.states[35].vx, -10.0, 1e-9);
  EXPECT_NEAR(t2.states[35].vy, 0.0, 1e-9);
  EXPECT_DOUBLE_EQ(t2.states[35].heading, 3.1415);  // psi_rad as given

  const Track& t2b = TrackOf(scenes[1], "2");
  EXPECT_EQ(t2b.category, TrackCategory::kScored);
  EXPECT_DOUBLE_EQ(t2b.states[0].x, 90.0);  // frame 41: 131 - 41
  EXPECT_NEAR(t2b.states[0].vx, -10.0, 1e-9);

  ASSERT_EQ(warnings.size(), 1u);  // track 2 only; no window was skipped
  EXPECT_NE(warnings[0].find(InteractionCsv()), std::string::npos);
  EXPECT_NE(warnings[0].find("track 2: vx/vy disagree with positions (max 20.0 m/s); using "
                             "position differences"),
            std::string::npos)
      << warnings[0];
}

// Windows of 40 frames every 10: starts 1, 11, ..., 61 (61 + 39 = 100), 7 scenes; track 2
// (frames 31..100) covers the windows starting at 31, 41, 51, 61.
TEST(InteractionTracks, WindowStrideCutsOverlappingScenes) {
  InteractionReadOptions options;
  options.window_stride = 10;
  const auto scenes = ReadInteractionTracks(InteractionCsv(), options);
  ASSERT_EQ(scenes.size(), 7u);
  int scored2 = 0;
  for (const Scenario& s : scenes) {
    const Track* t2 = s.FindTrack("2");
    scored2 += t2 && t2->category == TrackCategory::kScored;
  }
  EXPECT_EQ(scored2, 4);
  EXPECT_EQ(scenes[6].timestamps_ns[0], 6'100'000'000);  // frame 61
}

// Rows of a synthetic file; x advances vx * 0.1 s per frame.
struct Agent {
  std::string id, type;
  int first, last;
  double x0, y0, vx, vy;
};
std::string Rows(const std::string& case_id, const Agent& a, bool with_box) {
  std::ostringstream o;
  for (int f = a.first; f <= a.last; ++f) {
    const double t = 0.1 * (f - a.first);
    if (!case_id.empty()) o << case_id << ",";
    o << a.id << "," << f << "," << 100 * f << "," << a.type << "," << a.x0 + a.vx * t << ","
      << a.y0 + a.vy * t << "," << a.vx << "," << a.vy;
    if (with_box) o << "," << std::atan2(a.vy, a.vx) << ",4.5,2";
    o << "\n";
  }
  return o.str();
}
const char* kHeader = "track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,psi_rad,length,width\n";

// Released layout: <root>/maps/Synth.osm + <root>/train/Synth_train.csv, found by name.
TEST(InteractionTracks, CaseIdFileInReleasedLayout) {
  const fs::path root = TempDir("interaction_cases");
  fs::create_directories(root / "maps");
  fs::copy_file(InteractionOsm(), root / "maps" / "Synth.osm");
  std::string csv = std::string("case_id,") + kHeader;
  csv += Rows("1.0", {"1", "car", 1, 40, 0, 2.5, 10, 0}, true);
  csv += Rows("1.0", {"2", "car", 1, 20, 0, 5.5, 5, 0}, true);
  csv += Rows("2.0", {"3", "bicycle", 101, 140, 0, 0, 3, 0}, true);  // case 2 starts at 101
  csv += Rows("2.0", {"4", "truck", 101, 140, 50, 2.5, 8, 0}, true);
  const fs::path path = root / "train" / "Synth_train.csv";
  Write(path, csv);
  EXPECT_EQ(FindInteractionMapFor(path.string()), (root / "maps" / "Synth.osm").string());

  std::vector<std::string> warnings;
  const auto scenes = ReadInteractionTracks(path.string(), {}, &warnings);
  EXPECT_TRUE(warnings.empty()) << warnings[0];
  ASSERT_EQ(scenes.size(), 2u);
  EXPECT_EQ(scenes[0].id, "Synth_train_1");
  EXPECT_EQ(scenes[1].id, "Synth_train_2");
  EXPECT_EQ(scenes[0].city, "Synth");
  EXPECT_EQ(scenes[0].focal_track_id, "1");
  EXPECT_EQ(TrackOf(scenes[0], "2").category, TrackCategory::kUnscored);
  EXPECT_EQ(TrackOf(scenes[0], "2").NumValid(), 20);
  // Case 2: the cyclist has the lower id, the truck (a vehicle) is focal.
  EXPECT_EQ(scenes[1].focal_track_id, "4");
  EXPECT_EQ(TrackOf(scenes[1], "3").type, ObjectType::kCyclist);
  EXPECT_EQ(TrackOf(scenes[1], "3").category, TrackCategory::kScored);
  EXPECT_EQ(scenes[1].timestamps_ns[0], 10'100'000'000);         // frame 101
  EXPECT_DOUBLE_EQ(TrackOf(scenes[1], "4").states[10].x, 58.0);  // 50 + 8 m/s * 1 s
}

// Recorded layout three levels up: <root>/recorded_trackfiles/Synth/pedestrian_tracks_000.csv
// -> <root>/maps/Synth.osm. String ids, no psi/length/width.
TEST(InteractionTracks, PedestrianFileWithStringIdsAndNoBox) {
  const fs::path root = TempDir("interaction_pedestrians");
  fs::create_directories(root / "maps");
  fs::copy_file(InteractionOsm(), root / "maps" / "Synth.osm");
  std::string csv = "track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy\n";
  csv += Rows("", {"P10", "pedestrian/bicycle", 1, 40, 20, 0, -0.3, 0}, false);  // slow walker
  csv += Rows("", {"P2", "pedestrian/bicycle", 1, 40, 10, 0, 0, 0}, false);      // stands
  csv += Rows("", {"P1", "pedestrian/bicycle", 1, 40, 0, 0, 0, 1.2}, false);     // walks +y
  const fs::path path = root / "recorded_trackfiles" / "Synth" / "pedestrian_tracks_000.csv";
  Write(path, csv);
  const auto scenes = ReadInteractionTracks(path.string());
  ASSERT_EQ(scenes.size(), 1u);
  const Scenario& s = scenes[0];
  ASSERT_EQ(s.tracks.size(), 3u);
  EXPECT_EQ(s.tracks[0].id, "P1");  // natural order
  EXPECT_EQ(s.tracks[1].id, "P2");
  EXPECT_EQ(s.tracks[2].id, "P10");
  EXPECT_EQ(s.focal_track_id, "P1");  // no vehicles: the lowest scored id
  const Track& p1 = TrackOf(s, "P1");
  EXPECT_EQ(p1.type, ObjectType::kPedestrian);
  EXPECT_FALSE(p1.length_m.has_value());
  EXPECT_FALSE(p1.width_m.has_value());
  EXPECT_NEAR(p1.states[5].heading, kPi / 2, 1e-9);             // velocity direction
  EXPECT_NEAR(TrackOf(s, "P10").states[5].heading, kPi, 1e-9);  // 0.3 m/s: displacement
  EXPECT_DOUBLE_EQ(TrackOf(s, "P2").states[5].heading, 0.0);    // never moves
}

TEST(InteractionTracks, ColumnsInAnyOrderWithExplicitMap) {
  const fs::path dir = TempDir("interaction_shuffled");
  std::string csv = "width,vy,x,frame_id,agent_type,length,track_id,psi_rad,y,timestamp_ms,vx\n";
  for (int f = 1; f <= 40; ++f)
    csv += "2," + std::to_string(0) + "," + std::to_string(f) + "," + std::to_string(f) +
           ",car,4.5,7,0.25,2.5," + std::to_string(100 * f) + ",10\n";
  Write(dir / "shuffled.csv", csv);
  InteractionReadOptions options;
  options.map_path = InteractionOsm();
  const auto scenes = ReadInteractionTracks((dir / "shuffled.csv").string(), options);
  ASSERT_EQ(scenes.size(), 1u);
  EXPECT_EQ(scenes[0].city, "TestScenarioForScripts");  // the map's name
  const Track& t = TrackOf(scenes[0], "7");
  EXPECT_DOUBLE_EQ(t.states[3].x, 4.0);
  EXPECT_DOUBLE_EQ(t.states[3].y, 2.5);
  EXPECT_DOUBLE_EQ(t.states[3].heading, 0.25);
  EXPECT_DOUBLE_EQ(*t.length_m, 4.5);
  EXPECT_DOUBLE_EQ(*t.width_m, 2.0);
  EXPECT_EQ(scenes[0].timestamps_ns[3], 400'000'000);
}

TEST(InteractionTracks, MissingMapListsPlacesLooked) {
  const fs::path dir = fs::path(TempDir("interaction_no_map")) / "a" / "b";
  Write(dir / "Nowhere_val.csv", kHeader + Rows("", {"1", "car", 1, 40, 0, 0, 1, 0}, true));
  const std::string csv = (dir / "Nowhere_val.csv").string();
  ExpectInputError([&] { FindInteractionMapFor(csv); },
                   {csv, "Nowhere", (dir / "maps" / "Nowhere.osm").string(),
                    (dir.parent_path() / "maps" / "Nowhere.osm").string(),
                    (dir.parent_path().parent_path() / "maps" / "Nowhere.osm").string()});
  ExpectInputError([&] { ReadInteractionTracks(csv); }, {csv, "looked at"});
}

TEST(InteractionTracks, BadCsvNamesFileLineAndColumn) {
  const fs::path dir = TempDir("interaction_bad_csv");
  const std::string good = kHeader + Rows("", {"1", "car", 1, 40, 0, 0, 1, 0}, true);
  InteractionReadOptions options;
  options.map_path = InteractionOsm();
  auto expect = [&](const std::string& name, const std::string& text,
                    std::vector<std::string> parts) {
    SCOPED_TRACE(name);
    const std::string path = (dir / (name + ".csv")).string();
    Write(path, text);
    parts.push_back(path);
    ExpectInputError([&] { ReadInteractionTracks(path, options); }, parts);
  };
  auto line = [&](int n) {  // 1-based line of `good`
    std::istringstream in(good);
    std::string l;
    for (int i = 0; i < n; ++i) std::getline(in, l);
    return l;
  };
  auto with_line = [&](int n, const std::string& replacement) {
    std::string s = good;
    const std::string l = line(n);
    s.replace(s.find(l), l.size(), replacement);
    return s;
  };
  std::string no_vy = good;
  no_vy.replace(no_vy.find(",vy,"), 4, ",vz,");
  expect("missing_column", no_vy, {"line 1", "missing required column 'vy'"});
  expect("bad_number", with_line(3, "1,2,200,car,abc,0,1,0,0,4.5,2"),
         {"line 3, column x", "'abc' is not a number"});
  expect("nan", with_line(2, "1,1,100,car,0,0,nan,0,0,4.5,2"), {"line 2, column vx", "not finite"});
  expect("truncated", good.substr(0, good.size() - 12), {"line 41", "expected 11 columns, got"});
  expect("duplicate", good + line(5) + "\n", {"line 42", "track 1 frame 4 repeats line 5"});
  expect("bad_width", with_line(4, "1,3,300,car,0.2,0,1,0,0,4.5,wide"),
         {"line 4, column width", "not a number"});
  expect("unknown_type", with_line(4, "1,3,300,spaceship,0.2,0,1,0,0,4.5,2"),
         {"line 4, column agent_type", "unknown agent type 'spaceship'"});
  expect("empty", "", {"empty file"});
  expect("header_only", kHeader, {"no data rows"});
}

// Seeded byte mutations and truncations of the real files: each read either succeeds or
// throws cogdrive::Error — never crashes or throws anything else (run under ASan/UBSan too).
TEST(InteractionTracks, MutatedFilesFailCleanly) {
  const fs::path dir = TempDir("interaction_mutations");
  const std::string csv = ReadFileText(InteractionCsv()), osm = ReadFileText(InteractionOsm());
  std::mt19937 rng(20240607);
  const std::string alphabet = "0123456789.,-+eE\nnanif x<>\"=/ ";
  auto mutate = [&](std::string s) {
    const int edits = 1 + static_cast<int>(rng() % 4);
    for (int e = 0; e < edits && !s.empty(); ++e) {
      const size_t at = rng() % s.size();
      switch (rng() % 4) {
        case 0:
          s[at] = alphabet[rng() % alphabet.size()];
          break;
        case 1:
          s[at] = static_cast<char>(rng() % 256);
          break;
        case 2:
          s.erase(at, 1 + rng() % 20);
          break;
        default:
          s.resize(at);
          break;
      }
    }
    return s;
  };
  int ok = 0, failed = 0;
  for (int i = 0; i < 300; ++i) {
    const fs::path map_path = dir / "maps" / "Mut.osm", csv_path = dir / "m" / "Mut.csv";
    const bool mutate_map = i % 2 == 1;
    Write(map_path, mutate_map ? mutate(osm) : osm);
    Write(csv_path, mutate_map ? csv : mutate(csv));
    try {
      ReadInteractionTracks(csv_path.string());
      ++ok;
    } catch (const Error&) {
      ++failed;
    } catch (const std::exception& e) {
      ADD_FAILURE() << "mutation " << i << " threw a non-cogdrive error: " << e.what();
    }
  }
  EXPECT_GT(ok, 0);
  EXPECT_GT(failed, 0);
}

}  // namespace
}  // namespace cogdrive::io
