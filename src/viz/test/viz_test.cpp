// Tests of the viz module: world -> pixel mapping, and a small scene rendered to PNG whose
// pixels at hand-computed positions must have the expected colours.
//
// The scene (map frame, metres; y up; drawn at step 4):
//
//    y
//    5   +-------------------------- drivable area ------------[##]--------------+
//        |                                                     [##] p (20, 4.5)  |
//  3.5   |--------------------------- SOLID_WHITE -------------[##]--------------|
//        |     lane 2 (westbound)  <- bus (-10, 1.75)          [##]              |
//    0   |======================= DOUBLE_SOLID_YELLOW =========[##]==============|
//        |  AV (-15, -1.75) ->  focal (0, -1.75) ->  lane 1    [##]              |
// -3.5   |--------------------------- SOLID_WHITE -------------[##]--------------|
//   -5   +-----------------------------------------------------[##]--------------+
//       x=-50                                    crossing x = 18..22          x=50
#include <cairo.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <memory>
#include <string>

#include "cogdrive/core/error.h"
#include "cogdrive/map/map.h"
#include "cogdrive/viz/canvas.h"
#include "cogdrive/viz/scene_render.h"
#include "test_data.h"

// LeakSanitizer (COGDRIVE_SANITIZE builds): fontconfig, which Cairo's text API loads, keeps
// its configuration for the life of the process and never frees it. Not our leak; anything
// else still fails. Unused in builds without the sanitizer.
extern "C" const char* __lsan_default_suppressions() { return "leak:libfontconfig.so\n"; }

namespace cogdrive::viz {
namespace {

constexpr int kSteps = 10, kObserved = 5;  // drawn step: 4 (last observed)

Track MakeTrack(const std::string& id, ObjectType type, TrackCategory category, Vec2 at_step4,
                Vec2 velocity_per_step, double heading) {
  Track track;
  track.id = id;
  track.type = type;
  track.category = category;
  for (int t = 0; t < kSteps; ++t) {
    AgentState s;
    s.valid = true;
    s.x = at_step4.x + (t - 4) * velocity_per_step.x;
    s.y = at_step4.y + (t - 4) * velocity_per_step.y;
    s.heading = heading;
    s.vx = 10.0 * velocity_per_step.x;  // 0.1 s steps
    s.vy = 10.0 * velocity_per_step.y;
    track.states.push_back(s);
  }
  return track;
}

std::shared_ptr<Map> MakeMap() {
  auto map = std::make_shared<Map>();
  LaneSegment east;
  east.id = 1;
  east.left_boundary = {{-50, 0}, {50, 0}};
  east.right_boundary = {{-50, -3.5}, {50, -3.5}};
  east.centerline = {{-50, -1.75}, {50, -1.75}};
  east.left_mark_type = "DOUBLE_SOLID_YELLOW";
  east.right_mark_type = "SOLID_WHITE";
  LaneSegment west;
  west.id = 2;
  west.left_boundary = {{50, 0}, {-50, 0}};
  west.right_boundary = {{50, 3.5}, {-50, 3.5}};
  west.centerline = {{50, 1.75}, {-50, 1.75}};
  west.left_mark_type = "DOUBLE_SOLID_YELLOW";
  west.right_mark_type = "SOLID_WHITE";
  map->lane_segments = {east, west};
  Crossing crossing;
  crossing.id = 3;
  crossing.edge1[0] = {18, -5};
  crossing.edge1[1] = {18, 5};
  crossing.edge2[0] = {22, -5};
  crossing.edge2[1] = {22, 5};
  map->crossings = {crossing};
  map->drivable_areas = {{4, {{-50, -5}, {50, -5}, {50, 5}, {-50, 5}}}};
  return map;
}

Scenario MakeScene() {
  Scenario s;
  s.id = "viz_test";
  s.source = "test";
  s.dt_s = 0.1;
  s.num_timesteps = kSteps;
  s.num_observed = kObserved;
  for (int t = 0; t < kSteps; ++t) s.timestamps_ns.push_back(t * 100'000'000LL);
  s.focal_track_id = "focal";
  s.ego_track_id = "AV";
  s.tracks = {
      MakeTrack("focal", ObjectType::kVehicle, TrackCategory::kFocal, {0, -1.75}, {1, 0}, 0.0),
      MakeTrack("AV", ObjectType::kVehicle, TrackCategory::kUnscored, {-15, -1.75}, {1, 0}, 0.0),
      MakeTrack("p", ObjectType::kPedestrian, TrackCategory::kScored, {20, 4.5}, {0, -0.14},
                -0.5 * kPi),
      MakeTrack("bus", ObjectType::kBus, TrackCategory::kUnscored, {-10, 1.75}, {-1, 0}, kPi),
  };
  s.map = MakeMap();
  return s;
}

// A decoded PNG (ARGB32; our images are opaque, so premultiplication does not matter).
class Png {
 public:
  explicit Png(const std::string& path)
      : surface_(cairo_image_surface_create_from_png(path.c_str())) {}
  ~Png() { cairo_surface_destroy(surface_); }
  Png(const Png&) = delete;
  Png& operator=(const Png&) = delete;
  bool ok() const { return cairo_surface_status(surface_) == CAIRO_STATUS_SUCCESS; }
  int width() const { return cairo_image_surface_get_width(surface_); }
  int height() const { return cairo_image_surface_get_height(surface_); }
  // Colour of the pixel containing image point p (x right, y down).
  Color At(Vec2 p) const {
    const int x = static_cast<int>(std::floor(p.x)), y = static_cast<int>(std::floor(p.y));
    if (x < 0 || y < 0 || x >= width() || y >= height()) return {-1, -1, -1, -1};
    const unsigned char* row =
        cairo_image_surface_get_data(surface_) + y * cairo_image_surface_get_stride(surface_);
    const uint32_t v = reinterpret_cast<const uint32_t*>(row)[x];
    return {((v >> 16) & 0xff) / 255.0, ((v >> 8) & 0xff) / 255.0, (v & 0xff) / 255.0,
            ((v >> 24) & 0xff) / 255.0};
  }

 private:
  cairo_surface_t* surface_;
};

// Colours equal within 3/255 per channel (PNG is 8 bits per channel).
::testing::AssertionResult Near(Color actual, Color expected) {
  constexpr double kTol = 3.0 / 255.0;
  if (std::abs(actual.r - expected.r) <= kTol && std::abs(actual.g - expected.g) <= kTol &&
      std::abs(actual.b - expected.b) <= kTol)
    return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure()
         << "rgb(" << actual.r << ", " << actual.g << ", " << actual.b << ") != expected rgb("
         << expected.r << ", " << expected.g << ", " << expected.b << ")";
}

// The default view of MakeScene(): centred on the focal (0, -1.75); the farthest agent (the
// pedestrian, 20 m east) gives 25 m < 40 m, so the half-width is 40 m: 600 px / 40 m = 15 px/m.
// Pixel of world (x, y): (600 + 15 x, 600 - 15 (y + 1.75)), computed by hand here.
Vec2 ExpectedPixel(double x, double y) { return {600.0 + 15.0 * x, 600.0 - 15.0 * (y + 1.75)}; }

TEST(VizCanvas, ToPixelPutsViewCentreAtImageCentreAndYUp) {
  CanvasOptions options;
  options.width_px = 1200;
  options.height_px = 800;
  Canvas canvas(options);
  canvas.SetView({10, 20}, 50.0);  // 600 px / 50 m = 12 px/m
  EXPECT_DOUBLE_EQ(canvas.pixels_per_meter(), 12.0);
  const Vec2 c = canvas.ToPixel({10, 20});
  EXPECT_DOUBLE_EQ(c.x, 600.0);
  EXPECT_DOUBLE_EQ(c.y, 400.0);
  const Vec2 north = canvas.ToPixel({10, 30});  // +10 m y: 120 px up
  EXPECT_DOUBLE_EQ(north.x, 600.0);
  EXPECT_DOUBLE_EQ(north.y, 280.0);
  const Vec2 east = canvas.ToPixel({15, 20});  // +5 m x: 60 px right
  EXPECT_DOUBLE_EQ(east.x, 660.0);
  EXPECT_DOUBLE_EQ(east.y, 400.0);
}

TEST(VizCanvas, RejectsBadSizeAndView) {
  CanvasOptions options;
  options.width_px = 0;
  EXPECT_THROW(Canvas{options}, ConfigError);
  Canvas canvas;
  EXPECT_THROW(canvas.SetView({0, 0}, 0.0), ConfigError);
  EXPECT_THROW(canvas.SetView({std::nan(""), 0}, 10.0), ConfigError);
}

TEST(VizScene, DefaultViewCentresOnFocalAndFitsNearbyAgents) {
  Scenario s = MakeScene();
  SceneView view = ComputeSceneView(s, {});
  EXPECT_DOUBLE_EQ(view.center_m.x, 0.0);
  EXPECT_DOUBLE_EQ(view.center_m.y, -1.75);
  EXPECT_DOUBLE_EQ(view.half_width_m, 40.0);  // minimum

  // An agent 50 m east widens the view to 55 m; one 70 m away is beyond the 60 m fit radius.
  s.tracks.push_back(
      MakeTrack("far", ObjectType::kVehicle, TrackCategory::kUnscored, {50, -1.75}, {0, 0}, 0.0));
  s.tracks.push_back(MakeTrack("farther", ObjectType::kVehicle, TrackCategory::kUnscored,
                               {0, 68.25}, {0, 0}, 0.0));
  EXPECT_DOUBLE_EQ(ComputeSceneView(s, {}).half_width_m, 55.0);

  // Focal invalid at the drawn step: centred on the ego.
  s.tracks[0].states[4].valid = false;
  view = ComputeSceneView(s, {});
  EXPECT_DOUBLE_EQ(view.center_m.x, -15.0);
  EXPECT_DOUBLE_EQ(view.center_m.y, -1.75);

  SceneRenderOptions fixed;
  fixed.half_width_m = 25.0;
  EXPECT_DOUBLE_EQ(ComputeSceneView(s, fixed).half_width_m, 25.0);
}

TEST(VizScene, RendersPngWithExpectedColoursAtKnownPositions) {
  const std::string dir = testing::TempDir("viz_render");
  const std::string path = dir + "/scene.png";
  const Scenario s = MakeScene();
  RenderScenePng(s, {}, path);

  ASSERT_TRUE(std::filesystem::exists(path));
  const Png png(path);
  ASSERT_TRUE(png.ok());
  EXPECT_EQ(png.width(), 1200);
  EXPECT_EQ(png.height(), 1200);

  const MapStyle style;
  EXPECT_TRUE(Near(png.At({600, 600}), FocalColor())) << "focal at the image centre";
  EXPECT_TRUE(Near(png.At(ExpectedPixel(-15, -1.75)), EgoColor())) << "AV";
  EXPECT_TRUE(Near(png.At(ExpectedPixel(-10, 1.75)), ColorForType(ObjectType::kBus))) << "bus";
  // North of the road (+y up): a mirrored image would put the pedestrian 94 px lower.
  EXPECT_TRUE(Near(png.At(ExpectedPixel(20, 4.5)), ColorForType(ObjectType::kPedestrian)))
      << "pedestrian";
  EXPECT_TRUE(Near(png.At(ExpectedPixel(0, 28.25)), CanvasOptions{}.background))
      << "far from everything";
  EXPECT_TRUE(Near(png.At(ExpectedPixel(-30, 4.25)), style.drivable_area))
      << "drivable area outside the lanes";
  EXPECT_TRUE(Near(png.At(ExpectedPixel(-30, -2.6)), style.lane)) << "lane surface";

  // The double yellow line along y = 0 (two lines 2.4 px either side of its centre).
  int yellow = 0;
  const Vec2 on_line = ExpectedPixel(-30, 0.0);
  for (int dy = -8; dy <= 8; ++dy)
    yellow += Near(png.At(on_line + Vec2{0.5, dy + 0.5}), style.yellow_mark) ? 1 : 0;
  EXPECT_GE(yellow, 2);

  // Crossing: zebra stripes and the darker base alternate along its length (x = 21).
  int stripe = 0, base = 0;
  for (double y = -3.2; y <= -0.4; y += 0.05) {
    const Color c = png.At(ExpectedPixel(21, y));
    stripe += Near(c, style.crossing_stripe) ? 1 : 0;
    base += Near(c, style.crossing_base) ? 1 : 0;
  }
  EXPECT_GT(stripe, 5);
  EXPECT_GT(base, 5);
}

TEST(VizScene, SceneWithoutMapDrawsAgentsOnly) {
  const std::string dir = testing::TempDir("viz_no_map");
  Scenario s = MakeScene();
  s.map = nullptr;
  RenderScenePng(s, {}, dir + "/agents.png");
  const Png png(dir + "/agents.png");
  ASSERT_TRUE(png.ok());
  EXPECT_TRUE(Near(png.At({600, 600}), FocalColor()));
  EXPECT_TRUE(Near(png.At(ExpectedPixel(-30, 4.25)), CanvasOptions{}.background))
      << "no drivable area without a map";
}

TEST(VizScene, StepOutOfRangeThrowsNamingStepAndRange) {
  const Scenario s = MakeScene();
  const std::string dir = testing::TempDir("viz_bad_step");
  SceneRenderOptions options;
  options.step = kSteps;
  try {
    RenderScenePng(s, options, dir + "/x.png");
    FAIL() << "expected cogdrive::Error";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("step 10"), std::string::npos) << what;
    EXPECT_NE(what.find("0..9"), std::string::npos) << what;
  }
  options.step = -2;
  EXPECT_THROW(RenderScenePng(s, options, dir + "/x.png"), Error);
  EXPECT_FALSE(std::filesystem::exists(dir + "/x.png"));
}

TEST(VizScene, WriteIntoMissingDirectoryThrowsAndLeavesNoFile) {
  const std::string dir = testing::TempDir("viz_missing_dir");
  const std::string path = dir + "/missing/scene.png";
  try {
    RenderScenePng(MakeScene(), {}, path);
    FAIL() << "expected cogdrive::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
  EXPECT_FALSE(std::filesystem::exists(dir + "/missing"));
  EXPECT_TRUE(std::filesystem::is_empty(dir)) << "no temporary left behind";
}

TEST(VizScene, NonFiniteStatesAndMapPointsAreSkipped) {
  const std::string dir = testing::TempDir("viz_nan");
  Scenario s = MakeScene();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  Track bad =
      MakeTrack("bad", ObjectType::kCyclist, TrackCategory::kUnscored, {5, 1.75}, {1, 0}, 0.0);
  bad.states[4].x = nan;
  bad.states[2].heading = std::numeric_limits<double>::infinity();
  bad.length_m = nan;
  s.tracks.push_back(bad);
  Map map = *s.map;
  map.lane_segments[0].centerline.insert(map.lane_segments[0].centerline.begin() + 1, {nan, 0});
  map.drivable_areas[0].boundary.push_back({nan, nan});
  s.map = std::make_shared<Map>(map);
  SceneRenderOptions options;
  options.draw_future = true;
  RenderScenePng(s, options, dir + "/nan.png");  // throws if Cairo entered an error state
  const Png png(dir + "/nan.png");
  ASSERT_TRUE(png.ok());
  EXPECT_TRUE(Near(png.At({600, 600}), FocalColor()));
  EXPECT_TRUE(Near(png.At(ExpectedPixel(-30, 4.25)), MapStyle{}.drivable_area));
}

}  // namespace
}  // namespace cogdrive::viz
