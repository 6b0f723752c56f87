#!/usr/bin/env bash
# Runs every benchmark binary and prints its table; JSON copies go to BUILD_DIR/bench/.
# Usage: tools/run_bench.sh BUILD_DIR [benchmark filter regex]
# The environment's OPENBLAS_CORETYPE / OPENBLAS_L2_SIZE are left as they are.
set -euo pipefail
build=${1:-build}
filter=${2:-.}
out=$build/bench
mkdir -p "$out"
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
echo "OPENBLAS_CORETYPE=${OPENBLAS_CORETYPE:-<unset>}  date: $(date -u +%F)"
arch=$(sed -n 's/^COGDRIVE_ARCH_FLAGS:INTERNAL=//p' "$build/CMakeCache.txt" 2>/dev/null || true)
echo "instruction set: ${arch:-compiler default} (COGDRIVE_ARCH; docs/BENCHMARKS.md)"
for bin in "$build"/bin/cogdrive_bench*; do
  "$bin" --benchmark_filter="$filter" --benchmark_min_time=0.3 --benchmark_counters_tabular=true \
    --benchmark_out="$out/$(basename "$bin").json" --benchmark_out_format=json
done
