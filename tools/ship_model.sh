#!/usr/bin/env bash
# tools/ship_model.sh RUN_DIR — evaluates a training run's checkpoint and ships it (issue 7):
#   1. `cogdrive eval --json` of the checkpoint and of both baselines on the held-out
#      generated set (HELDOUT, default out/shipped/heldout) and on the real Argoverse 2
#      scenarios (AV2, default ../shared/data/av2) into RUN_DIR/eval/{heldout,av2}_*.json,
#      each also with `--targets scored` (RUN_DIR/eval/{heldout,av2}_scored_*.json),
#      with the exact commands in RUN_DIR/eval/commands.txt (each eval is skipped when its
#      JSON exists: a killed run resumes);
#   2. unless SHIP=0: the checkpoint is first copied to models/cogdrive.pt (and evaluated
#      there), then the model card models/cogdrive.card.{md,json} is written
#      (tools/model_card.py) from the run folder and those JSONs.
# CONFIG_PATH names the config the run was started with (default configs/cogdrive_cpu.json);
# for a run started from another run's checkpoint (train.init_checkpoint), STAGES lists the
# earlier stages, first first, space-separated, each RUN,CONFIG[,UNTIL_STEP,CHECKPOINT]
# (tools/model_card.py --stage), and the card lists every stage. NOTES: a Markdown file
# appended to the card (the validation-set selection table). PRIOR_CARD: a copy of the card
# JSON of the checkpoint the run started from, when its run folders are gone: its stages are
# listed first (tools/model_card.py --prior-card).
# MODEL_NAME (default cogdrive): ships models/MODEL_NAME.pt and its card; REAL (default
# ../shared/data/av2) with REAL_KEY (default av2) and REAL_TITLE name the real-data evals
# (the INTERACTION-timed model: REAL=../shared/data/interaction REAL_KEY=interaction).
# The model runs in eval's default 2 row blocks; outputs equal one block's within float
# rounding, so the numbers do not depend on the core count.
set -euo pipefail
cd "$(dirname "$0")/.."
RUN=${1:?usage: tools/ship_model.sh RUN_DIR}
BIN=${COGDRIVE_BIN:-build/bin/cogdrive}
HELDOUT=${HELDOUT:-out/shipped/heldout}
AV2=${REAL:-${AV2:-../shared/data/av2}}
REAL_KEY=${REAL_KEY:-av2}
NAME=${MODEL_NAME:-cogdrive}
SHIP=${SHIP:-1}
[ -f "$RUN/checkpoint.pt" ] || { echo "ship_model: no checkpoint $RUN/checkpoint.pt" >&2; exit 1; }
[ -x "$BIN" ] || { echo "ship_model: no binary $BIN (make build, or set COGDRIVE_BIN)" >&2; exit 1; }
E="$RUN/eval"
mkdir -p "$E"
: > "$E/commands.txt.tmp"
run_eval() {  # run_eval OUT_JSON ARGS...
  local out=$1; shift
  echo "cogdrive eval $* --json --no-progress > $(basename "$out")" >> "$E/commands.txt.tmp"
  [ -f "$out" ] && return
  echo "ship_model: cogdrive eval $*" >&2
  nice -n 10 "$BIN" eval "$@" --json --no-progress > "$out.tmp"
  mv -f "$out.tmp" "$out"
}
# The model is evaluated at the path the card names: the shipped copy, or the run's own file.
CKPT="$RUN/checkpoint.pt"
if [ "$SHIP" = 1 ]; then
  mkdir -p models
  cp -f "$RUN/checkpoint.pt" "models/$NAME.pt.tmp" && mv -f "models/$NAME.pt.tmp" "models/$NAME.pt"
  CKPT=models/$NAME.pt
fi
for ds in heldout "$REAL_KEY"; do
  data=$HELDOUT; [ "$ds" = "$REAL_KEY" ] && data=$AV2
  run_eval "$E/${ds}_model.json" --data "$data" --model "$CKPT"
  run_eval "$E/${ds}_constant-velocity.json" --data "$data" --predictor constant-velocity
  run_eval "$E/${ds}_lane-following.json" --data "$data" --predictor lane-following
  # Every scored track (AV2 SCORED + FOCAL; generated: tracks valid over the whole window).
  run_eval "$E/${ds}_scored_model.json" --data "$data" --model "$CKPT" --targets scored
  run_eval "$E/${ds}_scored_constant-velocity.json" --data "$data" --predictor constant-velocity --targets scored
  run_eval "$E/${ds}_scored_lane-following.json" --data "$data" --predictor lane-following --targets scored
done
mv -f "$E/commands.txt.tmp" "$E/commands.txt"
[ "$SHIP" = 1 ] || exit 0
card_args=(--config-path "${CONFIG_PATH:-configs/cogdrive_cpu.json}")
for stage in ${STAGES:-}; do card_args+=(--stage "$stage"); done
[ -n "${NOTES:-}" ] && card_args+=(--notes "$NOTES")
[ -n "${PRIOR_CARD:-}" ] && card_args+=(--prior-card "$PRIOR_CARD")
card_args+=(--real-key "$REAL_KEY")
[ -n "${REAL_TITLE:-}" ] && card_args+=(--real-title "$REAL_TITLE")
python3 tools/model_card.py --run "$RUN" --evals "$E" --checkpoint "models/$NAME.pt" --out "models/$NAME.card" "${card_args[@]}"
