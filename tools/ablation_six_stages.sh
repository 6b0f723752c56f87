#!/usr/bin/env bash
# tools/ablation_six_stages.sh — issue 14's full-budget ablations: the shipped model's whole
# six-stage lineage (configs/cogdrive_cpu*.json, 82 500 steps) retrained with one change per
# row applied to every stage, each stage from the row's previous stage (stage 3 from stage 2
# at step 22 500, as shipped), then scored like the shipped model.
#
#   ROWS="full no_modality_queries" bash tools/ablation_six_stages.sh   # in the background:
#   nohup bash tools/ablation_six_stages.sh > out/exp/full6.log 2>&1 &
#
# Rows: full (the shipped lineage), full_seed2 (train.seed 2 in every stage),
# no_modality_queries (model.modality_queries false), no_lmode (loss.mode_weight 0).
# Default ROWS: all four. Resumable: a finished stage is skipped (its checkpoint is at its
# last step), an unfinished one resumes from its last checkpoint, a scored row is skipped.
# Data: out/shipped/{train,heldout} (tools/train_shipped.sh) and out/realism/train (stage 6;
# made here when missing, as the card's command). About 2.6 h per row on one thread at
# ~70 scenes/s (2026-12-24); two rows side by side take about as long on 2 cores.
# Outputs per row, out/exp/full6_ROW/: sN/ (stage N's run), sN.json (its config), and the
# scores full6_ROW.eval.json (held-out focal), .heldout_scored.json, .av2.json and
# .av2_scored.json in out/exp/; `python3 tools/study_table.py --prefix full6` tabulates them.
# STEPS_SCALE=0.001 MAX_SCENES=200 HELDOUT=SMALL PREFIX=smoke: every stage's steps (and the
# branch step) scaled down and few scenes: a smoke run of the whole chain, not a result.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${COGDRIVE_BIN:-build/bin/cogdrive}
SCALE=${STEPS_SCALE:-1}
MAX_SCENES=${MAX_SCENES:-0}   # > 0: each stage reads at most this many training scenes (smoke runs)
HELDOUT=${HELDOUT:-out/shipped/heldout}
AV2=${AV2:-../shared/data/av2}
PREFIX=${PREFIX:-full6}
declare -A OVERRIDES=(
  [full]='{}'
  [full_seed2]='{"train.seed": 2}'
  [no_modality_queries]='{"model.modality_queries": false}'
  [no_lmode]='{"loss.mode_weight": 0.0}'
)
ROWS=${ROWS:-"full full_seed2 no_modality_queries no_lmode"}
# stage config, steps it trains to (the branch of stage 2 is 22 500 of its 40 000)
STAGES=(configs/cogdrive_cpu.json configs/cogdrive_cpu_continue.json configs/cogdrive_cpu_rare.json
        configs/cogdrive_cpu_calibrate.json configs/cogdrive_cpu_marginal.json configs/cogdrive_cpu_realism.json)
UNTIL=("" 22500 "" "" "" "")
[ -x "$BIN" ] || { echo "ablation_six_stages: no binary $BIN (make build)" >&2; exit 1; }
if [ ! -f out/realism/train/.done ] && [ ! -f out/realism/train/generate_config.json ]; then
  "$BIN" generate --out out/realism/train --scenes 6000 --seed 1100 --timing av2 --rare-share 0.1 --realism av2 --no-progress
  touch out/realism/train/.done
fi
last_step() { python3 -c "import json,sys; print(json.loads(open(sys.argv[1]).readlines()[-1])['step'])" "$1" 2>/dev/null || echo -1; }
for row in $ROWS; do
  [ -n "${OVERRIDES[$row]+x}" ] || { echo "ablation_six_stages: unknown row $row (rows: ${!OVERRIDES[*]})" >&2; exit 1; }
  name=${PREFIX}_$row dir=out/exp/${PREFIX}_$row
  if [ -f "out/exp/$name.av2_scored.json" ]; then echo "ablation_six_stages: have $name"; continue; fi
  mkdir -p "$dir"
  prev=""
  for i in "${!STAGES[@]}"; do
    n=$((i + 1)) run="$dir/s$((i + 1))"
    # The stage's config: the shipped stage's, the row's overrides, its own run folder and the
    # row's previous stage as init_checkpoint; the target step (scaled), where it stops.
    target=$(python3 - "${STAGES[$i]}" "${OVERRIDES[$row]}" "$run" "$prev" "$SCALE" "${UNTIL[$i]}" "$dir/s$n.json" "$MAX_SCENES" <<'PY'
import json, sys
base, over, run, prev, scale, until, out, max_scenes = sys.argv[1:9]
c = json.load(open(base))
for key, value in json.loads(over).items():
    section, field = key.split(".", 1)
    c[section][field] = value
scale = float(scale)
steps = max(2, round(c["train"]["steps"] * scale))
c["train"]["steps"] = steps
c["train"]["out_dir"] = run
c["train"]["checkpoint_every"] = max(1, min(c["train"].get("checkpoint_every", 500), steps))
c["optim"]["warmup_steps"] = max(1, min(c["optim"].get("warmup_steps", 0), steps // 2))
if prev:
    c["train"]["init_checkpoint"] = prev
else:
    c["train"].pop("init_checkpoint", None)
if int(max_scenes):
    c["data"]["max_scenes"] = int(max_scenes)
c["comment"] = f"tools/ablation_six_stages.sh: {base} with {over}, steps x {scale:g}"
json.dump(c, open(out, "w"), indent=1)
print(max(1, round(int(until) * scale)) if until else steps)
PY
)
    if [ "$(last_step "$run/log.jsonl")" -ge "$target" ] 2>/dev/null; then
      echo "ablation_six_stages: $name stage $n done (step $target)"
    else
      resume=(); [ -f "$run/checkpoint.pt" ] && resume=(--resume)
      until_arg=(); [ -n "${UNTIL[$i]}" ] && until_arg=(--until-step "$target")
      echo "ablation_six_stages: $name stage $n -> $run (to step $target)"
      nice -n 10 "$BIN" train "$dir/s$n.json" --threads 1 --no-progress "${resume[@]}" "${until_arg[@]}" >> "$dir/train.log" 2>&1
    fi
    prev="$run/checkpoint.pt"
    if [ -n "${UNTIL[$i]}" ]; then  # the branch: its own copy, as shipped (the run may go on later)
      cp -f "$prev" "$dir/s$n.branch.pt.tmp" && mv -f "$dir/s$n.branch.pt.tmp" "$dir/s$n.branch.pt"
      prev="$dir/s$n.branch.pt"
    fi
  done
  cp -f "$dir/train.log" "out/exp/$name.train.log"
  for spec in "eval:$HELDOUT:focal" "heldout_scored:$HELDOUT:scored" "av2:$AV2:focal" "av2_scored:$AV2:scored"; do
    IFS=: read -r key data targets <<< "$spec"
    out=out/exp/$name.$key.json
    [ -f "$out" ] && continue
    "$BIN" eval --data "$data" --model "$prev" --targets "$targets" --json --no-progress > "$out.tmp"
    mv -f "$out.tmp" "$out"
  done
  echo "ablation_six_stages: $name scored (out/exp/$name.*.json)"
done
