#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "cogdrive/io/scene_summary.h"
#include "test_data.h"

namespace cogdrive::io {
namespace {

TEST(SceneSummary, JsonAndTableRowCountTheScene) {
  Scenario s;
  s.id = "x";
  s.city = "c";
  s.focal_track_id = "f";
  s.num_timesteps = 3;
  s.num_observed = 2;
  Track a, b;
  a.type = ObjectType::kPedestrian;
  b.type = ObjectType::kVehicle;
  s.tracks = {a, b};
  const auto j = nlohmann::json::parse(SceneSummaryJson(s));
  EXPECT_EQ(j["scenario_id"], "x");
  EXPECT_EQ(j["num_tracks"], 2);
  EXPECT_EQ(j["num_lane_segments"], 0);  // no map
  EXPECT_EQ(j["object_types"]["pedestrian"], 1);
  EXPECT_EQ(nlohmann::ordered_json::parse(SceneSummaryJson(s)).begin().key(), "scenario_id");
  const std::string row = SceneTableRow(s);
  EXPECT_EQ(row.size(), SceneTableHeader().size());  // fixed-width columns
  EXPECT_EQ(row.substr(0, 2), "x ");
}

TEST(FindScene, PicksByIdOrIndexAndSaysWhatWasFound) {
  const std::string dir = testing::SharedData() + "/av2";
  LoadSummary summary;
  std::string why;
  const auto second = FindScene(dir, {}, 1, "", &summary, &why);
  ASSERT_TRUE(second) << why;
  EXPECT_EQ(second->id, "24520ce8-038f-4e5e-a455-8c06877504ab");  // sources sorted by path
  const auto by_id = FindScene(dir, {}, 0, second->id, &summary, &why);
  ASSERT_TRUE(by_id);
  EXPECT_EQ(by_id->id, second->id);
  EXPECT_FALSE(FindScene(dir, {}, 9, "", &summary, &why));
  EXPECT_EQ(why, dir + ": no scene #9 (found 4)");
  EXPECT_FALSE(FindScene(dir, {}, 0, "nope", &summary, &why));
  EXPECT_EQ(why, dir + ": no scene 'nope' (found 4)");
}

}  // namespace
}  // namespace cogdrive::io
