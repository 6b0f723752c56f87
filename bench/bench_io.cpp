// Reading real data: one Argoverse 2 scenario + map (target < 10 ms), the parquet reader's
// throughput, the map JSON alone, the INTERACTION reader, lane-graph queries.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "cogdrive/core/file_util.h"
#include "cogdrive/io/av2.h"
#include "cogdrive/io/interaction.h"
#include "cogdrive/io/parquet.h"
#include "cogdrive/map/lane_graph.h"

namespace {

std::string Data() {
  const char* env = std::getenv("COGDRIVE_SHARED_DATA");
  return env ? env : COGDRIVE_SHARED_DATA;
}
// The largest of the four shared scenarios.
const std::string kId = "f4eaa49a-74a1-4829-81b2-052a650878c3";
std::string Parquet() { return Data() + "/av2/" + kId + "/scenario_" + kId + ".parquet"; }
std::string MapJson() { return Data() + "/av2/" + kId + "/log_map_archive_" + kId + ".json"; }

void BM_Av2ScenarioAndMap(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(cogdrive::io::ReadAv2Scenario(Parquet()));
}
BENCHMARK(BM_Av2ScenarioAndMap)->Unit(benchmark::kMillisecond);

void BM_Av2MapJson(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(cogdrive::io::ReadAv2Map(MapJson()));
}
BENCHMARK(BM_Av2MapJson)->Unit(benchmark::kMillisecond);

// All columns of the parquet file decoded from memory; bytes/s = file size / time.
void BM_ParquetAllColumns(benchmark::State& state) {
  const auto bytes = cogdrive::ReadFileBytes(Parquet());
  for (auto _ : state) {
    cogdrive::io::parquet::Reader reader("bench", bytes);
    for (const auto& c : reader.columns()) benchmark::DoNotOptimize(reader.ReadColumn(c.name));
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * bytes.size()));
}
BENCHMARK(BM_ParquetAllColumns)->Unit(benchmark::kMillisecond);

void BM_InteractionTracksAndMap(benchmark::State& state) {
  const std::string csv =
      Data() + "/interaction/recorded_trackfiles/TestScenarioForScripts/vehicle_tracks_000.csv";
  for (auto _ : state) benchmark::DoNotOptimize(cogdrive::io::ReadInteractionTracks(csv));
}
BENCHMARK(BM_InteractionTracksAndMap)->Unit(benchmark::kMillisecond);

void BM_LaneGraphNearest(benchmark::State& state) {
  auto map = cogdrive::io::ReadAv2Map(MapJson());
  cogdrive::LaneGraph graph(map);
  const auto& c = map->lane_segments[0].centerline[0];
  for (auto _ : state) benchmark::DoNotOptimize(graph.NearestLanes({c.x + 1.0, c.y}, 10.0));
}
BENCHMARK(BM_LaneGraphNearest)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
