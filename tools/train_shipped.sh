#!/usr/bin/env bash
# tools/train_shipped.sh — data and training of the shipped CogDrive model (issue 7).
#
#   bash tools/train_shipped.sh            # or in the background:
#   nohup bash tools/train_shipped.sh > out/train_shipped.log 2>&1 &
#
# Idempotent and resumable: every step is skipped when its result is already there, so
# re-running the same command continues where a killed run stopped.
#   1. Training set: TRAIN_CHUNKS chunks of CHUNK_SCENES generated scenes (AV2 timing, 5 s
#      history + 6 s future at 10 Hz; all 8 layouts; RARE_SHARE of the scenes with a rare
#      behaviour) into out/shipped/train/part-NN, chunk NN with seed TRAIN_SEED + NN. A chunk
#      counts as done when its .done marker exists; an unfinished chunk is regenerated.
#   2. Held-out set: HELDOUT_SCENES scenes with seed HELDOUT_SEED into out/shipped/heldout
#      (other seeds give other simulations and other random geometry).
#   3. Training: `cogdrive train configs/cogdrive_cpu.json`, with --resume whenever
#      OUT_DIR/checkpoint.pt exists (checkpoints every train.checkpoint_every steps; a run at
#      its last step resumes to a no-op). 1 thread, nice -n 10.
#   4. Held-out evaluation of the model and both baselines into OUT_DIR/eval_*.json.
#   5. With ABLATIONS=1 (default), the three ablation configs the same way.
# The binary is copied to out/shipped/bin/cogdrive at each start, so rebuilding build-model
# while this runs does not change the program under a running step.
# Defaults: 12 x 2000 = 24000 training scenes (~30-60 min of generation on 2 busy cores),
# 2000 held-out scenes; training time: see docs/MODEL.md.
set -euo pipefail
cd "$(dirname "$0")/.."

BIN_SRC=${COGDRIVE_BIN:-build-model/bin/cogdrive}
CONFIG=${CONFIG:-configs/cogdrive_cpu.json}
DATA=${DATA:-out/shipped}
TRAIN_CHUNKS=${TRAIN_CHUNKS:-12}
CHUNK_SCENES=${CHUNK_SCENES:-2000}
TRAIN_SEED=${TRAIN_SEED:-1000}
HELDOUT_SCENES=${HELDOUT_SCENES:-2000}
HELDOUT_SEED=${HELDOUT_SEED:-9001}
RARE_SHARE=${RARE_SHARE:-0.1}
GEN_THREADS=${GEN_THREADS:-2}
ABLATIONS=${ABLATIONS:-1}
NICE="nice -n 10"

mkdir -p "$DATA/bin"
exec 9> "$DATA/.lock"
if ! flock -n 9; then echo "train_shipped: another instance holds $DATA/.lock" >&2; exit 1; fi

log() { echo "[$(date '+%F %T')] $*"; }
[ -x "$BIN_SRC" ] || { echo "train_shipped: no binary $BIN_SRC (build: cmake --build build-model --target cogdrive)" >&2; exit 1; }
cp -f "$BIN_SRC" "$DATA/bin/cogdrive.new" && mv -f "$DATA/bin/cogdrive.new" "$DATA/bin/cogdrive"
BIN="$DATA/bin/cogdrive"
export COGDRIVE_THREADS=1 OMP_NUM_THREADS=1

generate() {  # generate DIR SCENES SEED
  local dir=$1 scenes=$2 seed=$3
  if [ -f "$dir/.done" ]; then log "have $dir ($scenes scenes, seed $seed)"; return; fi
  rm -rf "$dir"
  log "generating $dir: $scenes scenes, seed $seed"
  $NICE "$BIN" generate --out "$dir" --scenes "$scenes" --seed "$seed" --timing av2 \
    --rare-share "$RARE_SHARE" --threads "$GEN_THREADS" --no-progress
  touch "$dir/.done"
}

for ((i = 0; i < TRAIN_CHUNKS; ++i)); do
  generate "$DATA/train/part-$(printf %02d "$i")" "$CHUNK_SCENES" $((TRAIN_SEED + i))
done
generate "$DATA/heldout" "$HELDOUT_SCENES" "$HELDOUT_SEED"

out_dir_of() { python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['train']['out_dir'])" "$1"; }

train_and_eval() {  # train_and_eval CONFIG
  local config=$1 out
  out=$(out_dir_of "$config")
  local resume=()
  [ -f "$out/checkpoint.pt" ] && resume=(--resume)
  log "training $config -> $out ${resume[*]}"
  $NICE "$BIN" train "$config" "${resume[@]}" --threads 1
  log "evaluating $out on $DATA/heldout"
  $NICE "$BIN" eval --data "$DATA/heldout" --model "$out/checkpoint.pt" --json > "$out/eval_heldout.json.tmp"
  mv -f "$out/eval_heldout.json.tmp" "$out/eval_heldout.json"
  for p in constant-velocity lane-following; do
    [ -f "$DATA/eval_$p.json" ] && continue
    $NICE "$BIN" eval --data "$DATA/heldout" --predictor "$p" --json > "$DATA/eval_$p.json.tmp"
    mv -f "$DATA/eval_$p.json.tmp" "$DATA/eval_$p.json"
  done
}

train_and_eval "$CONFIG"
if [ "$ABLATIONS" = 1 ]; then
  for c in configs/cogdrive_cpu_no_modality_queries.json configs/cogdrive_cpu_no_lmode.json \
           configs/cogdrive_cpu_no_modality_queries_no_lmode.json; do
    train_and_eval "$c"
  done
fi
log "done"
