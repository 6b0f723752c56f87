#!/usr/bin/env bash
# tools/planner_study.sh — a planner lever measured on the closed-loop benchmarks of
# docs/PLANNER.md, then tabulated (tools/planner_study.py):
#   log    the real-scene table (tools/real_scene_table.sh: every AV2 scene from 3.0 / 4.0 /
#          5.0 s, log replay, --compare);
#   idm    the same with reactive agents;
#   other  the same from 2.0 / 2.5 / 3.5 / 4.5 s;
#   egos   other drivers' seats: every moving vehicle of the scenes as the ego, from 3.0 /
#          4.0 / 5.0 s, tree + model (tools/other_egos.py; PYTHON: a python3 with numpy);
#   generated  `cogdrive sim GEN --planner tree` on the generated benchmark.
# Usage: tools/planner_study.sh OUT "SIM FLAGS" [GEN]
#   OUT        output folder (a finished part is skipped: delete it to rerun)
#   SIM FLAGS  extra `cogdrive sim` flags, e.g. "--config lever.json" or "--horizon 40"; "" for none
#   GEN        generated scenes (default out/gen240sl): the 240 of `cogdrive generate --out
#              DIR --scenes 240 --seed 4242 --rare-share 0.2` (README's Generate command)
# COGDRIVE_BIN: the binary (default build/bin/cogdrive); copy it when rebuilding meanwhile.
# Every column but the whole-cycle p99 is deterministic (the work budget); measure the p99
# on a quiet machine.
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 2 ] || { sed -n '2,16p' "$0" >&2; exit 2; }
out=$1 flags=$2 gen=${3:-out/gen240sl}
bin=${COGDRIVE_BIN:-build/bin/cogdrive}
[ -x "$bin" ] || { echo "planner_study: no binary $bin (make build)" >&2; exit 1; }
[ -d "$gen" ] || { echo "planner_study: no generated scenes in $gen" >&2; exit 1; }
export COGDRIVE_BIN=$bin
mkdir -p "$out"
table() {  # part, agents, starts...
  local part=$1 agents=$2; shift 2
  [ -d "$out/$part" ] && return 0
  AGENTS=$agents SIM_FLAGS="$flags" tools/real_scene_table.sh "$out/$part.tmp" ../shared/data/av2 "$@" \
    > "$out/$part.tmp.md"
  mv "$out/$part.tmp.md" "$out/$part.md"
  mv "$out/$part.tmp" "$out/$part"
  for f in "$out/$part.tmp.start_"*.log; do mv "$f" "${f/.tmp/}"; done
}
table log log 3.0 4.0 5.0
table idm idm 3.0 4.0 5.0
table other log 2.0 2.5 3.5 4.5
if [ ! -d "$out/egos" ]; then
  "${PYTHON:-/usr/bin/python3}" tools/other_egos.py "$out/egos.tmp" --flags "$flags" > "$out/egos.tmp.md"
  mv "$out/egos.tmp.md" "$out/egos.md"
  mv "$out/egos.tmp" "$out/egos"
fi
if [ ! -d "$out/generated" ]; then
  # shellcheck disable=SC2086
  "$bin" sim "$gen" --planner tree --pictures 0 --no-progress $flags --out "$out/generated.tmp" \
    > "$out/generated.log" 2>&1
  mv "$out/generated.tmp" "$out/generated"
fi
python3 tools/planner_study.py "$out"
