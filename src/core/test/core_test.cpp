#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <random>

#include "cogdrive/core/box.h"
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

// WrapAngle skips fmod where fmod is exact (|a + pi| < 2 pi returns a + pi itself): the same
// bits as the plain formula, over wrapped and unwrapped angles, large ones and the edges.
TEST(Geometry, WrapAngleEqualsTheFmodFormulaBitForBit) {
  auto reference = [](double a) {
    a = std::fmod(a + kPi, 2.0 * kPi);
    if (a < 0) a += 2.0 * kPi;
    return a - kPi;
  };
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> near(-3 * kPi, 3 * kPi), far(-1e5, 1e5);
  std::vector<double> angles = {0.0, kPi, -kPi, 2 * kPi, -2 * kPi, 3 * kPi, -3 * kPi, std::nextafter(kPi, 0.0),
                                std::nextafter(-kPi, 0.0), 1e300, -1e300};
  for (int i = 0; i < 20000; ++i) angles.push_back(i % 2 ? near(rng) : far(rng));
  for (double a : angles) {
    const double x = WrapAngle(a), y = reference(a);
    ASSERT_EQ(std::memcmp(&x, &y, sizeof x), 0) << a << ": " << x << " against " << y;
  }
  EXPECT_TRUE(std::isnan(WrapAngle(std::nan(""))));
  EXPECT_TRUE(std::isnan(WrapAngle(std::numeric_limits<double>::infinity())));
}

// An independent reference for SeparateBoxes: the gap as the smallest distance between a
// corner and an edge segment (both ways, 32 pairs), the overlap as the least push along the
// four axes from the corners' projections.
double ReferenceGap(const OrientedBox& a, const OrientedBox& b) {
  const auto ca = a.Corners(), cb = b.Corners();
  double d = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) {
      d = std::min(d, PointSegmentDistance(ca[i], cb[j], cb[(j + 1) % 4]));
      d = std::min(d, PointSegmentDistance(cb[i], ca[j], ca[(j + 1) % 4]));
    }
  return d;
}
double ReferenceDepth(const OrientedBox& a, const OrientedBox& b) {
  const auto ca = a.Corners(), cb = b.Corners();
  double best = std::numeric_limits<double>::infinity();
  for (double h : {a.heading, b.heading})
    for (double t : {h, h + kPi / 2}) {
      const Vec2 n{std::cos(t), std::sin(t)};
      double amin = 1e300, amax = -1e300, bmin = 1e300, bmax = -1e300;
      for (const Vec2& c : ca) amin = std::min(amin, Dot(c, n)), amax = std::max(amax, Dot(c, n));
      for (const Vec2& c : cb) bmin = std::min(bmin, Dot(c, n)), bmax = std::max(bmax, Dot(c, n));
      if (amax < bmin || bmax < amin) return 0.0;  // separated along n
      best = std::min({best, bmax - amin, amax - bmin});
    }
  return best;
}

// Random pairs of car-sized boxes, disjoint and overlapping: the gap and the depth agree with
// the references, and moving a along the normal by the signed distance makes them touch.
TEST(Box, SeparationAgreesWithCornerEdgeReference) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> pos(-8, 8), heading(-kPi, kPi), size(0.5, 5.0);
  int disjoint = 0, overlapping = 0;
  for (int trial = 0; trial < 4000; ++trial) {
    const OrientedBox a{{pos(rng), pos(rng)}, heading(rng), size(rng), size(rng)};
    const OrientedBox b{{pos(rng), pos(rng)}, heading(rng), size(rng), size(rng)};
    const BoxSeparation s = SeparateBoxes(a, b);
    const BoxSeparation sf = SeparateBoxes(BoxFrame::Of(a), BoxFrame::Of(b));
    ASSERT_EQ(s.distance, sf.distance);
    ASSERT_NEAR(Norm(s.normal), 1.0, 1e-12);
    if (s.distance > 0) {
      ++disjoint;
      ASSERT_FALSE(BoxesOverlap(a, b));
      ASSERT_NEAR(s.distance, ReferenceGap(a, b), 1e-9) << "trial " << trial;
    } else {
      ++overlapping;
      ASSERT_TRUE(BoxesOverlap(a, b));
      ASSERT_NEAR(-s.distance, ReferenceDepth(a, b), 1e-9) << "trial " << trial;
    }
    // a moved by -distance along the normal (towards b when apart, out of b when
    // overlapping) just touches b.
    const OrientedBox moved{a.center - s.distance * s.normal, a.heading, a.length_m, a.width_m};
    ASSERT_NEAR(SeparateBoxes(moved, b).distance, 0.0, 1e-9) << "trial " << trial;
  }
  EXPECT_GT(disjoint, 1000);
  EXPECT_GT(overlapping, 300);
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
