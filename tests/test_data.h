// tests/test_data.h — where the tests find ../shared/data (real files, never copied here).
#pragma once

#include <cstdlib>
#include <filesystem>
#include <string>

namespace cogdrive::testing {

// The shared data folder: $COGDRIVE_SHARED_DATA if set, else the one beside the checkout.
inline std::string SharedData() {
  if (const char* env = std::getenv("COGDRIVE_SHARED_DATA")) return env;
  return COGDRIVE_SHARED_DATA;
}
inline std::string Av2Dir(const std::string& id) { return SharedData() + "/av2/" + id; }
inline std::string Av2Parquet(const std::string& id) {
  return Av2Dir(id) + "/scenario_" + id + ".parquet";
}
inline std::string Av2MapJson(const std::string& id) {
  return Av2Dir(id) + "/log_map_archive_" + id + ".json";
}
inline const char* kAv2Ids[] = {"24520ce8-038f-4e5e-a455-8c06877504ab",
                                "f4eaa49a-74a1-4829-81b2-052a650878c3",
                                "08a8b0c9-f93f-4ade-bcaa-e5348aeca381",
                                "624a047f-598b-4d2f-ba4b-27e6699896dc"};
inline std::string InteractionCsv() {
  return SharedData() + "/interaction/recorded_trackfiles/TestScenarioForScripts/vehicle_tracks_000.csv";
}
inline std::string InteractionOsm() {
  return SharedData() + "/interaction/maps/TestScenarioForScripts.osm";
}
// A fresh empty temporary folder for one test.
inline std::string TempDir(const std::string& name) {
  auto dir = std::filesystem::temp_directory_path() / ("cogdrive_test_" + name);
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

}  // namespace cogdrive::testing
