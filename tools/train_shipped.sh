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
#   3. Training, in stages, each from the previous one's checkpoint (train.init_checkpoint),
#      each with --resume whenever its OUT_DIR/checkpoint.pt exists (checkpoints every
#      train.checkpoint_every steps; a finished stage resumes to a no-op). 1 thread, nice -n 10.
#        stage 1  configs/cogdrive_cpu.json           20 000 steps
#        stage 2  configs/cogdrive_cpu_continue.json  40 000 more steps; at BRANCH_STEP (22 500)
#                 it stops once (--until-step) and its checkpoint is kept as stage 3's init
#        stage 3  configs/cogdrive_cpu_rare.json      10 000 steps with rare behaviours 4x per epoch
#        stage 4  configs/cogdrive_cpu_calibrate.json 12 000 steps: Lcls on probabilities (issue 14)
#        stage 5  configs/cogdrive_cpu_marginal.json  10 000 steps: per-agent winners and scores
#        stage 6  configs/cogdrive_cpu_realism.json    8 000 steps, with REALISM_SCENES more
#                 scenes generated with track realism (--realism av2, seed REALISM_SEED) into
#                 out/realism/train
#   4. Validation set: VAL_SCENES scenes with seed VAL_SEED into out/shipped/val, and
#      tools/select_on_validation.sh at each choice the shipped model went through (the
#      held-out set is never used for a choice): stage 2 or 3 (RULE=mr), stage 3 or 4
#      (RULE=brier), then stage 4, 5 or 6 (RULE=brier, TARGETS=scored). A stage that loses
#      to the one before it ends the chain there (the later stages start from it).
#   5. tools/ship_model.sh on the chosen run: `cogdrive eval` of the model and both baselines
#      on the held-out set and the real AV2 scenarios into its eval/, then (SHIP=1, default)
#      the checkpoint copied to models/cogdrive.pt with its card models/cogdrive.card.md
#      (every stage listed, the selection table appended).
#   6. With STUDY=1 (default), tools/train_study.sh: the ablations, the features choice and
#      two other sizes, each retrained for a fraction of the steps on the same data.
# The binary is copied to out/shipped/bin/cogdrive at each start, so rebuilding build/
# while this runs does not change the program under a running step.
# Defaults: 12 x 2000 = 24000 training scenes (~30-60 min of generation on 2 busy cores),
# 2000 held-out scenes; training time: see docs/MODEL.md.
set -euo pipefail
cd "$(dirname "$0")/.."

BIN_SRC=${COGDRIVE_BIN:-build/bin/cogdrive}
CONFIG=${CONFIG:-configs/cogdrive_cpu.json}
CONTINUE_CONFIG=configs/cogdrive_cpu_continue.json
RARE_CONFIG=configs/cogdrive_cpu_rare.json
CALIBRATE_CONFIG=configs/cogdrive_cpu_calibrate.json
MARGINAL_CONFIG=configs/cogdrive_cpu_marginal.json
REALISM_CONFIG=configs/cogdrive_cpu_realism.json
REALISM_DATA=${REALISM_DATA:-out/realism/train}
REALISM_SCENES=${REALISM_SCENES:-6000}
REALISM_SEED=${REALISM_SEED:-1100}
BRANCH_STEP=22500
VAL_SCENES=${VAL_SCENES:-2000}
VAL_SEED=${VAL_SEED:-9101}
DATA=${DATA:-out/shipped}
TRAIN_CHUNKS=${TRAIN_CHUNKS:-12}
CHUNK_SCENES=${CHUNK_SCENES:-2000}
TRAIN_SEED=${TRAIN_SEED:-1000}
HELDOUT_SCENES=${HELDOUT_SCENES:-2000}
HELDOUT_SEED=${HELDOUT_SEED:-9001}
RARE_SHARE=${RARE_SHARE:-0.1}
GEN_THREADS=${GEN_THREADS:-2}
SHIP=${SHIP:-1}
STUDY=${STUDY:-1}
NICE="nice -n 10"

mkdir -p "$DATA/bin"
exec 9> "$DATA/.lock"
if ! flock -n 9; then echo "train_shipped: another instance holds $DATA/.lock" >&2; exit 1; fi

log() { echo "[$(date '+%F %T')] $*"; }
[ -x "$BIN_SRC" ] || { echo "train_shipped: no binary $BIN_SRC (make build)" >&2; exit 1; }
cp -f "$BIN_SRC" "$DATA/bin/cogdrive.new" && mv -f "$DATA/bin/cogdrive.new" "$DATA/bin/cogdrive"
BIN="$DATA/bin/cogdrive"
export COGDRIVE_THREADS=1 OMP_NUM_THREADS=1

generate() {  # generate DIR SCENES SEED [MORE GENERATE FLAGS]
  local dir=$1 scenes=$2 seed=$3
  shift 3
  if [ -f "$dir/.done" ]; then log "have $dir ($scenes scenes, seed $seed)"; return; fi
  rm -rf "$dir"
  log "generating $dir: $scenes scenes, seed $seed $*"
  $NICE "$BIN" generate --out "$dir" --scenes "$scenes" --seed "$seed" --timing av2 \
    --rare-share "$RARE_SHARE" --threads "$GEN_THREADS" --no-progress "$@"
  touch "$dir/.done"
}

for ((i = 0; i < TRAIN_CHUNKS; ++i)); do
  generate "$DATA/train/part-$(printf %02d "$i")" "$CHUNK_SCENES" $((TRAIN_SEED + i))
done
generate "$DATA/heldout" "$HELDOUT_SCENES" "$HELDOUT_SEED"
generate "$DATA/val" "$VAL_SCENES" "$VAL_SEED"

out_dir_of() { python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['train']['out_dir'])" "$1"; }

init_of() { python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['train'].get('init_checkpoint', ''))" "$1"; }

train() {  # train CONFIG [ARGS...]
  local config=$1 out
  shift
  out=$(out_dir_of "$config")
  local resume=()
  [ -f "$out/checkpoint.pt" ] && resume=(--resume)
  log "training $config -> $out ${resume[*]} $*"
  $NICE "$BIN" train "$config" "${resume[@]}" --threads 1 "$@"
}

STAGE1=$(out_dir_of "$CONFIG") STAGE2=$(out_dir_of "$CONTINUE_CONFIG") STAGE3=$(out_dir_of "$RARE_CONFIG")
BRANCH=$(init_of "$RARE_CONFIG")
train "$CONFIG"
if [ ! -f "$BRANCH" ]; then
  train "$CONTINUE_CONFIG" --until-step "$BRANCH_STEP"
  step=$(python3 -c "import json; print(json.loads(open('$STAGE2/log.jsonl').readlines()[-1])['step'])")
  [ "$step" = "$BRANCH_STEP" ] || { echo "train_shipped: $STAGE2 is at step $step, past $BRANCH_STEP: $BRANCH cannot be made" >&2; exit 1; }
  cp -f "$STAGE2/checkpoint.pt" "$BRANCH.tmp" && mv -f "$BRANCH.tmp" "$BRANCH"
fi
train "$CONTINUE_CONFIG"
train "$RARE_CONFIG"
ship() {  # ship RUN CONFIG "EARLIER STAGES" NOTES
  log "shipping $1 (SHIP=$SHIP)"
  COGDRIVE_BIN="$BIN" HELDOUT="$DATA/heldout" SHIP="$SHIP" CONFIG_PATH="$2" NOTES="$4" \
    STAGES="$3" bash tools/ship_model.sh "$1"
}
select_between() {  # select_between OUT_DIR NAME=CHECKPOINT...  (RULE / TARGETS from the caller)
  local out=$1
  shift
  COGDRIVE_BIN="$BIN" bash tools/select_on_validation.sh "$out" "$DATA/val" "$@"
}
STAGE4=$(out_dir_of "$CALIBRATE_CONFIG") STAGE5=$(out_dir_of "$MARGINAL_CONFIG") STAGE6=$(out_dir_of "$REALISM_CONFIG")
UP_TO_2="$STAGE1,$CONFIG" UP_TO_3="$STAGE1,$CONFIG $STAGE2,$CONTINUE_CONFIG,$BRANCH_STEP,$BRANCH"
log "choosing between $STAGE2 and $STAGE3 on $DATA/val"
chosen=$(select_between "$DATA/select" stage2_to_40000="$STAGE2/checkpoint.pt" stage3_rare="$STAGE3/checkpoint.pt")
log "chosen: $chosen"
if [ "$chosen" != stage3_rare ]; then
  ship "$STAGE2" "$CONTINUE_CONFIG" "$UP_TO_2" "$DATA/select/selection.md"
else
  train "$CALIBRATE_CONFIG"
  chosen=$(RULE=brier select_between "$DATA/select4" stage3="$STAGE3/checkpoint.pt" stage4="$STAGE4/checkpoint.pt")
  log "chosen: $chosen"
  if [ "$chosen" != stage4 ]; then
    ship "$STAGE3" "$RARE_CONFIG" "$UP_TO_3" "$DATA/select4/selection.md"
  else
    train "$MARGINAL_CONFIG"
    generate "$REALISM_DATA" "$REALISM_SCENES" "$REALISM_SEED" --realism av2
    train "$REALISM_CONFIG"
    chosen=$(RULE=brier TARGETS=scored select_between "$DATA/select6" stage4="$STAGE4/checkpoint.pt" \
               stage5="$STAGE5/checkpoint.pt" stage6="$STAGE6/checkpoint.pt")
    log "chosen: $chosen"
    case "$chosen" in
      stage4) ship "$STAGE4" "$CALIBRATE_CONFIG" "$UP_TO_3 $STAGE3,$RARE_CONFIG" "$DATA/select6/selection.md" ;;
      stage5) ship "$STAGE5" "$MARGINAL_CONFIG" "$UP_TO_3 $STAGE3,$RARE_CONFIG $STAGE4,$CALIBRATE_CONFIG" "$DATA/select6/selection.md" ;;
      *) ship "$STAGE6" "$REALISM_CONFIG" "$UP_TO_3 $STAGE3,$RARE_CONFIG $STAGE4,$CALIBRATE_CONFIG $STAGE5,$MARGINAL_CONFIG" \
           "$DATA/select6/selection.md" ;;
    esac
  fi
fi
if [ "$STUDY" = 1 ]; then
  log "matched-budget study (tools/train_study.sh)"
  COGDRIVE_BIN="$BIN" HELDOUT="$DATA/heldout" bash tools/train_study.sh
fi
log "done"
