#!/usr/bin/env bash
# Coverage-guided fuzzing of the parsers with libFuzzer (clang + ASan/UBSan), seeded with
# the real files in ../shared/data. Usage: tools/fuzz.sh [seconds per target, default 60]
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-60}
data=$(realpath ../shared/data)
CC=clang CXX=clang++ cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCOGDRIVE_SANITIZE=ON \
  -DCOGDRIVE_FUZZ=ON -DCOGDRIVE_PYTHON=OFF -DCOGDRIVE_BUILD_TESTS=OFF -DCOGDRIVE_BUILD_BENCH=OFF -DCMAKE_CXX_COMPILER_LAUNCHER= >/dev/null
cmake --build build-fuzz -j"$(nproc)" --target fuzz_parquet fuzz_av2_map fuzz_interaction_csv fuzz_lanelet2_osm make_parquet_seeds
corpus=build-fuzz/corpus
mkdir -p $corpus/{parquet,av2_map,interaction_csv,lanelet2_osm}
cp "$data"/av2/*/scenario_*.parquet $corpus/parquet/
build-fuzz/bin/make_parquet_seeds $corpus/parquet  # LIST columns (a submission, null/empty lists)
cp "$data"/av2/*/log_map_archive_*.json $corpus/av2_map/
cp "$data"/interaction/recorded_trackfiles/*/*.csv $corpus/interaction_csv/
cp "$data"/interaction/maps/*.osm $corpus/lanelet2_osm/
export COGDRIVE_FUZZ_OSM="$data/interaction/maps/TestScenarioForScripts.osm"
status=0
for t in parquet av2_map interaction_csv lanelet2_osm; do
  echo "== fuzz_$t for ${secs}s"
  log=build-fuzz/fuzz_$t.log
  if build-fuzz/bin/fuzz_$t -max_total_time="$secs" -max_len=400000 -rss_limit_mb=4096 \
      -print_final_stats=1 $corpus/$t >"$log" 2>&1; then
    grep -E 'stat::number_of_executed_units|stat::peak_rss_mb' "$log"
  else
    echo "fuzz_$t FAILED (crash input saved in the current folder); log: $log"
    grep -E 'ERROR|SUMMARY' "$log" | head -5
    status=1
  fi
done
exit $status
