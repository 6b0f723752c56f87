#!/usr/bin/env bash
# The real-scene closed-loop table (issue 13; docs/PLANNER.md): every
# Argoverse 2 scene in DATA (default ../shared/data/av2) from each start time, the three
# standard variants (`cogdrive sim --compare`), DATA.md's target speeds, the deterministic
# work budget; per run progress against the logged AV, at-fault collisions, fallbacks and the
# whole cycle's p50 / p99; then one line per variant.
# MODEL=CHECKPOINT: the learned variants' model (default the shipped one).
# SIM_FLAGS="...": more `cogdrive sim` flags, e.g. "--work-budget 60" or "--config FILE".
# Usage: [AGENTS=log|idm] [MODEL=...] [SIM_FLAGS=...] tools/real_scene_table.sh [OUT_DIR] [DATA] [START ...]   (default out/real_table, 3.0 4.0 5.0)
set -euo pipefail
out=${1:-out/real_table}
data=${2:-../shared/data/av2}
shift $(( $# > 2 ? 2 : $# )) || true
starts=("$@")
[ ${#starts[@]} -eq 0 ] && starts=(3.0 4.0 5.0)
bin=${COGDRIVE_BIN:-build/bin/cogdrive}
mkdir -p "$(dirname "$out")"
agents=${AGENTS:-log}   # AGENTS=idm: reactive agents (issue 15)
speeds=24520ce8=4,f4eaa49a=8,08a8b0c9=8,624a047f=8,*=8
dirs=()
for st in "${starts[@]}"; do
  "$bin" sim "$data" --compare --agents "$agents" ${MODEL:+--model "$MODEL"} --start "$st" --target-speed "$speeds" --pictures 0 ${SIM_FLAGS:-} --out "$out/start_$st" \
    > "$out.start_$st.log" 2>&1 || { cat "$out.start_$st.log"; exit 1; }
  dirs+=("$out/start_$st")
done
python3 "$(dirname "$0")/real_scene_table.py" "${dirs[@]}"
