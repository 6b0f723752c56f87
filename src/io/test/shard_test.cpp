#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"
#include "cogdrive/io/dataset.h"
#include "cogdrive/io/shard.h"

namespace cogdrive::io {
namespace {

namespace fs = std::filesystem;

std::string TempDir() {
  const fs::path dir = fs::temp_directory_path() / ("cogdrive_shard_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir.string();
}

std::shared_ptr<Map> SmallMap(double offset) {
  auto map = std::make_shared<Map>();
  LaneSegment a;
  a.id = 1;
  a.centerline = {{offset, 0}, {10, 0}};
  a.left_boundary = {{offset, 1.6}, {10, 1.6}};
  a.right_boundary = {{offset, -1.6}, {10, -1.6}};
  a.successors = {2};
  a.left_neighbor = 3;
  a.left_mark_type = "DASHED_WHITE";
  a.speed_limit_mps = 13.89;
  LaneSegment b = a;
  b.id = 2;
  b.is_intersection = true;
  b.lane_type = LaneType::kBike;
  b.predecessors = {1};
  b.successors.clear();
  b.left_neighbor.reset();
  b.speed_limit_mps.reset();
  map->lane_segments = {a, b};
  Crossing c;
  c.id = 7;
  c.edge1[0] = {0, 0};
  c.edge1[1] = {1, 0};
  c.edge2[0] = {0, 3};
  c.edge2[1] = {1, 3};
  map->crossings.push_back(c);
  map->drivable_areas.push_back({9, {{0, 0}, {10, 0}, {10, 5}}});
  return map;
}

Scenario SmallScene(const std::string& id, std::shared_ptr<const Map> map) {
  Scenario s;
  s.id = id;
  s.source = "generated";
  s.city = "roundabout";
  s.dt_s = 0.1;
  s.num_timesteps = 4;
  s.num_observed = 2;
  for (int t = 0; t < 4; ++t) s.timestamps_ns.push_back(int64_t(t) * 100000000);
  s.focal_track_id = "f";
  for (const char* tid : {"f", "n"}) {
    Track track;
    track.id = tid;
    track.type = tid[0] == 'f' ? ObjectType::kVehicle : ObjectType::kCyclist;
    track.category = tid[0] == 'f' ? TrackCategory::kFocal : TrackCategory::kScored;
    track.length_m = 4.5;
    if (tid[0] == 'f') track.width_m = 1.8;
    for (int t = 0; t < 4; ++t) {
      AgentState st;
      st.valid = !(tid[0] == 'n' && t == 0);
      st.x = 1.25 * t + 0.1;
      st.y = -2.0 / 3.0 * t;
      st.heading = 0.3 - t;
      st.vx = 12.5;
      st.vy = -1e-17;
      track.states.push_back(st);
    }
    s.tracks.push_back(track);
  }
  s.interaction_labels.push_back({"n", -1, -0.8});
  s.tags["layout"] = "roundabout";
  s.tags["rare"] = "late_yield";
  s.map = std::move(map);
  return s;
}

void ExpectSameScene(const Scenario& a, const Scenario& b) {
  // Everything except source_path (the reader names the shard record there).
  Scenario a2 = a, b2 = b;
  a2.source_path = b2.source_path = "";
  EXPECT_EQ(EncodeScenario(a2, 0), EncodeScenario(b2, 0));
  ASSERT_EQ(a.map != nullptr, b.map != nullptr);
  if (a.map) {
    EXPECT_EQ(EncodeMap(*a.map), EncodeMap(*b.map));
  }
}

TEST(Shard, RoundTripsScenesAndSharesMaps) {
  const std::string path = TempDir() + "/round_trip.cdshard";
  auto map = SmallMap(0);
  std::vector<Scenario> scenes = {SmallScene("a", map), SmallScene("b", map),
                                  SmallScene("c", SmallMap(0)),   // same content, other object
                                  SmallScene("d", SmallMap(1)),   // another map
                                  SmallScene("e", nullptr)};
  {
    ShardWriter w(path);
    for (const auto& s : scenes) w.Add(s);
    w.Finish();
  }
  ShardReader r(path);
  ASSERT_EQ(r.num_scenes(), 5);
  EXPECT_EQ(r.num_maps(), 2);  // a, b, c share one record
  for (int i = 4; i >= 0; --i) {  // random access, any order
    const Scenario s = r.ReadScene(i);
    EXPECT_EQ(s.source_path, path + "#" + std::to_string(i));
    EXPECT_EQ(SourceFileOf(s.source_path), path);
    ExpectSameScene(scenes[i], s);
  }
  EXPECT_EQ(r.ReadScene(0).map.get(), r.ReadScene(2).map.get());  // shared on read
  EXPECT_FALSE(r.ReadScene(1).tracks[1].states[0].valid);
  EXPECT_EQ(r.ReadScene(1).tracks[1].width_m, std::nullopt);
  EXPECT_THROW(r.ReadScene(5), std::out_of_range);
}

TEST(Shard, ReadsVersionOneWithoutSpeedLimits) {
  // A version-1 shard (what builds before the speed limits wrote) still reads: its lanes
  // have no speed limit and everything else is the same. Version 2 keeps the limit.
  const std::string dir = TempDir();
  const Scenario scene = SmallScene("a", SmallMap(0));
  for (uint32_t version : {1u, 2u}) {
    const std::string path = dir + "/v" + std::to_string(version) + ".cdshard";
    {
      ShardWriter w(path, 3, version);
      w.Add(scene);
      w.Finish();
    }
    const Scenario back = ShardReader(path).ReadScene(0);
    ASSERT_NE(back.map, nullptr);
    const auto& lanes = back.map->lane_segments;
    ASSERT_EQ(lanes.size(), 2u);
    if (version == 1) {
      EXPECT_FALSE(lanes[0].speed_limit_mps.has_value());
      Map without = *scene.map;
      for (auto& lane : without.lane_segments) lane.speed_limit_mps.reset();
      EXPECT_EQ(EncodeMap(*back.map), EncodeMap(without));
    } else {
      ASSERT_TRUE(lanes[0].speed_limit_mps.has_value());
      EXPECT_DOUBLE_EQ(*lanes[0].speed_limit_mps, 13.89);
      EXPECT_FALSE(lanes[1].speed_limit_mps.has_value());
    }
  }
  EXPECT_THROW(ShardWriter(dir + "/v3.cdshard", 3, 3), ConfigError);
}

TEST(Shard, SourceFileOfLeavesOtherPathsAlone) {
  EXPECT_EQ(SourceFileOf("data/av2/x/scenario_x.parquet"), "data/av2/x/scenario_x.parquet");
  EXPECT_EQ(SourceFileOf("maps/odd#name.osm"), "maps/odd#name.osm");  // not an index
  EXPECT_EQ(SourceFileOf("s.cdshard#"), "s.cdshard#");
  EXPECT_EQ(SourceFileOf("s.cdshard#12"), "s.cdshard");
}

TEST(Shard, SameScenesGiveByteIdenticalFiles) {
  const std::string dir = TempDir();
  for (const char* name : {"/x.cdshard", "/y.cdshard"}) {
    ShardWriter w(dir + name);
    w.Add(SmallScene("a", SmallMap(0)));
    w.Add(SmallScene("b", SmallMap(2)));
    w.Finish();
  }
  EXPECT_EQ(ReadFileBytes(dir + "/x.cdshard"), ReadFileBytes(dir + "/y.cdshard"));
}

TEST(Shard, UnfinishedWriterLeavesNothing) {
  const std::string path = TempDir() + "/unfinished.cdshard";
  {
    ShardWriter w(path);
    w.Add(SmallScene("a", SmallMap(0)));
  }
  EXPECT_FALSE(fs::exists(path));
  for (const auto& entry : fs::directory_iterator(TempDir()))
    EXPECT_EQ(entry.path().string().find("unfinished.cdshard.tmp"), std::string::npos);
}

// The message of the InputError thrown by f(), or "" when nothing is thrown.
template <typename F>
std::string ErrorOf(F f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(Shard, CorruptionIsReportedWithFileAndRecord) {
  const std::string path = TempDir() + "/corrupt.cdshard";
  {
    ShardWriter w(path);
    w.Add(SmallScene("a", SmallMap(0)));
    w.Add(SmallScene("b", SmallMap(0)));
    w.Finish();
  }
  const std::vector<uint8_t> good = ReadFileBytes(path);
  auto write = [&](const std::vector<uint8_t>& bytes) {
    WriteFileAtomic(path, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
  };
  // Flip one byte inside the last scene record (just before the index).
  std::vector<uint8_t> bad = good;
  const size_t index_size = 3 * 24 + 12;
  bad[bad.size() - index_size - 5] ^= 0x40;
  write(bad);
  {
    ShardReader r(path);  // header and index are intact
    EXPECT_NO_THROW(r.ReadScene(0));
    const std::string msg = ErrorOf([&] { r.ReadScene(1); });
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    EXPECT_NE(msg.find("scene 1"), std::string::npos) << msg;
    EXPECT_NE(msg.find("checksum"), std::string::npos) << msg;
  }
  bad = good;
  bad.resize(bad.size() - 7);  // truncated
  write(bad);
  EXPECT_NE(ErrorOf([&] { ShardReader r(path); }).find("truncated"), std::string::npos);
  bad = good;
  bad[0] = 'X';
  write(bad);
  EXPECT_NE(ErrorOf([&] { ShardReader r(path); }).find("bad magic"), std::string::npos);
  bad = good;
  bad[8] = 99;  // version
  write(bad);
  EXPECT_NE(ErrorOf([&] { ShardReader r(path); }).find("unsupported version 99"), std::string::npos);
  bad = good;
  bad[bad.size() - 20] ^= 1;  // inside the index
  write(bad);
  EXPECT_NE(ErrorOf([&] { ShardReader r(path); }).find("index"), std::string::npos);
}

TEST(Shard, DatasetWalkerReadsShards) {
  const std::string dir = TempDir() + "/walk";
  fs::create_directories(dir);
  {
    ShardWriter w(dir + "/scenes-000.cdshard");
    w.Add(SmallScene("a", SmallMap(0)));
    w.Add(SmallScene("b", SmallMap(0)));
    w.Finish();
  }
  const auto sources = ListSceneSources(dir);
  ASSERT_EQ(sources.size(), 1u);
  EXPECT_EQ(sources[0].kind, SourceKind::kShard);
  std::vector<std::string> ids;
  const auto summary = ForEachScene(dir, {}, [&](const Scenario& s) {
    ids.push_back(s.id);
    return true;
  });
  EXPECT_EQ(summary.num_scenes, 2);
  EXPECT_EQ(ids, (std::vector<std::string>{"a", "b"}));
}

}  // namespace
}  // namespace cogdrive::io
