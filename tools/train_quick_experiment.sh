#!/usr/bin/env bash
# tools/train_quick_experiment.sh NAME STEPS [OVERRIDES_JSON] — one row of docs/MODEL.md's
# experiment table: configs/quick_interaction.json with train.steps = STEPS, out_dir
# out/exp/NAME (checkpoints every 2000 steps; run again, a killed row resumes) and the dotted-key overrides (e.g. '{"loss.focal_weight": 4.0,
# "model.mode_score": "focal"}'), trained on 1 thread, then the held-out focal metrics.
# Data: out/quick_train and out/quick_heldout (commands in configs/quick_interaction.json).
# BASE=CONFIG and HELDOUT=PATH run the same on another config and held-out set (e.g.
# BASE=configs/cogdrive_cpu.json HELDOUT=out/shipped/heldout/scenes-00000.cdshard).
set -euo pipefail
cd "$(dirname "$0")/.."
NAME=$1 STEPS=$2 OVERRIDES=${3:-"{}"}
BIN=${COGDRIVE_BIN:-build/bin/cogdrive}
BASE=${BASE:-configs/quick_interaction.json}
HELDOUT=${HELDOUT:-out/quick_heldout}
mkdir -p out/exp
python3 - "$NAME" "$STEPS" "$OVERRIDES" "$BASE" <<'PY'
import json, sys
name, steps, over = sys.argv[1], int(sys.argv[2]), json.loads(sys.argv[3])
c = json.load(open(sys.argv[4]))
c["train"].update(steps=steps, out_dir="out/exp/" + name, checkpoint_every=min(steps, 2000))
for key, value in over.items():
    section, field = key.split(".", 1)
    c[section][field] = value
json.dump(c, open(f"out/exp/{name}.json", "w"), indent=1)
PY
t0=$(date +%s)
# A killed row resumes from its last checkpoint (every 2000 steps) when run again.
RESUME=(); [ -f "out/exp/$NAME/checkpoint.pt" ] && RESUME=(--resume)
"$BIN" train "out/exp/$NAME.json" --threads 1 "${RESUME[@]}" >> "out/exp/$NAME.train.log" 2>&1
t1=$(date +%s)
"$BIN" eval --data "$HELDOUT" --model "out/exp/$NAME/checkpoint.pt" --json --no-progress > "out/exp/$NAME.eval.json"
python3 - "$NAME" $((t1 - t0)) <<'PY'
import json, sys
d = json.load(open(f"out/exp/{sys.argv[1]}.eval.json"))
r = d["rare"]["yield_or_aggressive"]
print(f"{sys.argv[1]}: train {sys.argv[2]} s  minFDE_6 {d['minFDE_6']:.2f}  MR_6 {d['MR_6']:.3f}  "
      f"minADE_6 {d['minADE_6']:.2f}  minFDE_1 {d['minFDE_1']:.2f}  brier_6 {d['brier_minFDE_6']:.2f}  "
      f"jointFDE_6 {d['minJointFDE_6']:.2f}  rare {r['minFDE_6']:.2f} / {r['MR_6']:.3f}")
PY
