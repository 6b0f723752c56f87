#!/usr/bin/env bash
# Peak RSS of `cogdrive train` at 2 000 and 20 000 scenes (issue 16's memory bar), features
# extracted in the run and then reused, REPS times each (docs/BENCHMARKS.md, *Training memory*).
# Usage: tools/train_rss.sh [REPS (default 2)] [CONFIG (default configs/cogdrive_cpu_calibrate.json)]
# The config's data.train must hold >= 20 000 scenes (the shipped model's: out/shipped/train).
set -euo pipefail
cd "$(dirname "$0")/.."
reps=${1:-2}
config=${2:-configs/cogdrive_cpu_calibrate.json}
work=$(mktemp -d /tmp/train_rss.XXXXXX)
for n in 2000 20000; do
  /usr/bin/python3 - "$config" "$n" "$work" <<'PY'
import json, sys
config, n, work = sys.argv[1], int(sys.argv[2]), sys.argv[3]
c = json.load(open(config))
c["data"]["max_scenes"] = n
c["train"].update({"out_dir": f"{work}/run{n}", "steps": 50, "threads": 1, "init_checkpoint": ""})
json.dump(c, open(f"{work}/config{n}.json", "w"))
PY
done
for rep in $(seq "$reps"); do
  for n in 2000 20000; do
    rm -rf "$work/run$n"
    /usr/bin/time -f %M -o "$work/rss" build/bin/cogdrive train "$work/config$n.json" --threads 1 >"$work/log" 2>&1
    echo "scenes $n rep $rep extracted: $(cat "$work/rss") kB"
    rm -f "$work/run$n/checkpoint.pt"
    /usr/bin/time -f %M -o "$work/rss" build/bin/cogdrive train "$work/config$n.json" --threads 1 >"$work/log" 2>&1
    echo "scenes $n rep $rep reused:    $(cat "$work/rss") kB"
  done
done
rm -rf "$work"
