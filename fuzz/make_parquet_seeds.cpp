// Writes seed files for fuzz_parquet that reach the LIST paths: a submission-shaped table
// (strings, a double, two LIST<DOUBLE>) and an optional LIST with null and empty lists over
// several pages and row groups, SNAPPY and UNCOMPRESSED. Usage: make_parquet_seeds DIR
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "cogdrive/io/parquet_writer.h"

namespace pq = cogdrive::io::parquet;

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_parquet_seeds DIR\n");
    return 2;
  }
  const std::string dir = argv[1];
  std::vector<std::string> scenarios, tracks;
  std::vector<double> probability;
  std::vector<std::vector<double>> xs, ys;
  for (int s = 0; s < 2; ++s)
    for (int t = 0; t < 3; ++t)
      for (int k = 0; k < 6; ++k) {
        scenarios.push_back("scenario-" + std::to_string(s));
        tracks.push_back(std::to_string(1000 + t));
        probability.push_back((k + 1) / 21.0);
        std::vector<double> x, y;
        for (int i = 0; i < 60; ++i) x.push_back(100.0 * s + 0.5 * i * k), y.push_back(-2.0 * t + 0.1 * i);
        xs.push_back(x);
        ys.push_back(y);
      }
  std::vector<std::optional<std::vector<double>>> optional_lists;
  for (int r = 0; r < 40; ++r)
    optional_lists.push_back(r % 5 == 3 ? std::nullopt : std::optional(std::vector<double>(r % 7, 0.25 * r)));
  for (const auto codec : {pq::WriteCodec::kSnappy, pq::WriteCodec::kUncompressed}) {
    const std::string suffix = codec == pq::WriteCodec::kSnappy ? "_snappy.parquet" : "_plain.parquet";
    pq::WriterOptions o;
    o.codec = codec;
    pq::WriteFile(dir + "/submission" + suffix,
                  {pq::WriteColumn::String("scenario_id", scenarios), pq::WriteColumn::String("track_id", tracks),
                   pq::WriteColumn::Double("probability", probability),
                   pq::WriteColumn::DoubleList("predicted_trajectory_x", xs),
                   pq::WriteColumn::DoubleList("predicted_trajectory_y", ys)},
                  o);
    o.rows_per_page = 6;
    o.rows_per_group = 16;
    std::vector<int64_t> ids;
    for (int r = 0; r < 40; ++r) ids.push_back(r * 1000003);
    pq::WriteFile(dir + "/lists" + suffix,
                  {pq::WriteColumn::Int64("id", ids), pq::WriteColumn::OptionalDoubleList("values", optional_lists)}, o);
  }
  return 0;
}
