#include <gtest/gtest.h>

#include <filesystem>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"
#include "cogdrive/core/geometry.h"
#include "cogdrive/core/scenario.h"
#include "test_data.h"

namespace cogdrive {
namespace {

TEST(Geometry, WrapAngleAndPoseFrames) {
  EXPECT_NEAR(WrapAngle(3 * kPi / 2), -kPi / 2, 1e-12);
  EXPECT_NEAR(WrapAngle(-3 * kPi / 2), kPi / 2, 1e-12);
  const Pose2 pose{{10, 5}, kPi / 2};  // at (10,5) facing +y
  const Vec2 local = pose.ToLocal({10, 7});
  EXPECT_NEAR(local.x, 2.0, 1e-12);  // 2 m ahead
  EXPECT_NEAR(local.y, 0.0, 1e-12);
  const Vec2 back = pose.ToParent({0, 1});  // 1 m to its left = -x
  EXPECT_NEAR(back.x, 9.0, 1e-12);
  EXPECT_NEAR(back.y, 5.0, 1e-12);
}

TEST(Scenario, ObjectTypeNamesRoundTrip) {
  for (int i = 0; i < kNumObjectTypes; ++i) {
    const auto type = static_cast<ObjectType>(i);
    EXPECT_EQ(ParseObjectType(ToString(type)), type);
  }
  EXPECT_FALSE(ParseObjectType("spaceship"));
}

Scenario TinyScene() {
  Scenario s;
  s.id = "tiny";
  s.num_timesteps = 3;
  s.num_observed = 2;
  Track t;
  t.id = "a";
  t.states.resize(3);
  t.states[1].valid = true;
  s.tracks.push_back(t);
  s.focal_track_id = "a";
  return s;
}

TEST(Scenario, ValidateRejectsBrokenInvariants) {
  EXPECT_NO_THROW(ValidateScenario(TinyScene()));
  auto s = TinyScene();
  s.tracks[0].states[1].x = std::nan("");
  EXPECT_THROW(ValidateScenario(s), InputError);
  s = TinyScene();
  s.focal_track_id = "nobody";
  EXPECT_THROW(ValidateScenario(s), InputError);
  s = TinyScene();
  s.tracks.push_back(s.tracks[0]);
  try {
    ValidateScenario(s);
    FAIL() << "duplicate track accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("duplicate track 'a'"), std::string::npos);
  }
  s = TinyScene();
  s.num_observed = 4;
  EXPECT_THROW(ValidateScenario(s), InputError);
  EXPECT_EQ(TinyScene().tracks[0].FirstValid(), 1);
  EXPECT_EQ(TinyScene().tracks[0].NumValid(), 1);
}

TEST(FileUtil, AtomicWriteLeavesNoTemporary) {
  const std::string dir = testing::TempDir("atomic");
  const std::string path = dir + "/out.txt";
  WriteFileAtomic(path, "hello");
  EXPECT_EQ(ReadFileText(path), "hello");
  int files = 0;
  for (auto& e : std::filesystem::directory_iterator(dir)) files += e.is_regular_file();
  EXPECT_EQ(files, 1);
  EXPECT_THROW(WriteFileAtomic(dir + "/missing/out.txt", "x"), Error);
  EXPECT_THROW(ReadFileBytes(dir + "/nope"), InputError);
  {
    AtomicFile uncommitted(dir + "/never.txt");
    WriteFileAtomic(uncommitted.temp_path(), "partial");
  }  // destroyed without Commit: the temporary is removed, the target never appears
  EXPECT_FALSE(std::filesystem::exists(dir + "/never.txt"));
  files = 0;
  for (auto& e : std::filesystem::directory_iterator(dir)) files += e.is_regular_file();
  EXPECT_EQ(files, 1);
}

}  // namespace
}  // namespace cogdrive
