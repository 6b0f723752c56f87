#!/usr/bin/env bash
# tools/select_on_validation.sh OUT_DIR VAL_DIR NAME=CHECKPOINT... — picks the model to ship
# among candidate checkpoints on a validation set that is neither the training nor the
# held-out test set (issue 7: the card's held-out numbers must not be the ones the choice
# was made on).
#   1. `cogdrive eval --json` of every candidate and of the lane-following baseline on
#      VAL_DIR into OUT_DIR/NAME.json (skipped when the JSON exists);
#   2. the rule, fixed before looking: the lowest mean of MR_6 overall and MR_6 on the
#      rare-behaviour scenes (the two numbers the issue's bar is on), ties broken by minFDE_6;
#   3. OUT_DIR/selection.md (a table of every candidate and the choice; tools/model_card.py
#      --notes appends it to the card) and the chosen NAME on stdout.
# Example:
#   bash tools/select_on_validation.sh out/select out/shipped/val \
#     stage2=out/runs/cogdrive_continue/checkpoint.pt rare=out/runs/cogdrive_rare/checkpoint.pt
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:?usage: tools/select_on_validation.sh OUT_DIR VAL_DIR NAME=CHECKPOINT...}
VAL=${2:?usage: tools/select_on_validation.sh OUT_DIR VAL_DIR NAME=CHECKPOINT...}
shift 2
[ $# -ge 1 ] || { echo "select_on_validation: no candidates" >&2; exit 1; }
BIN=${COGDRIVE_BIN:-build/bin/cogdrive}
mkdir -p "$OUT"
run_eval() {  # run_eval OUT_JSON ARGS...
  local out=$1; shift
  [ -f "$out" ] && return
  echo "select_on_validation: cogdrive eval $*" >&2
  nice -n 10 "$BIN" eval "$@" --json --no-progress > "$out.tmp"
  mv -f "$out.tmp" "$out"
}
names=()
for spec in "$@"; do
  name=${spec%%=*}; ckpt=${spec#*=}
  [ -f "$ckpt" ] || { echo "select_on_validation: $name: no checkpoint $ckpt" >&2; exit 1; }
  run_eval "$OUT/$name.json" --data "$VAL" --model "$ckpt"
  names+=("$name=$ckpt")
done
run_eval "$OUT/lane-following.json" --data "$VAL" --predictor lane-following
python3 - "$OUT" "$VAL" "${names[@]}" <<'PY'
import json, os, sys
out, val, specs = sys.argv[1], sys.argv[2], sys.argv[3:]
def metrics(path):
    d = json.load(open(path))
    r = d["rare"]["tagged"]
    return {"n": d["num_scenes"], "fde": d["minFDE_6"], "mr": d["MR_6"], "rare_n": r["num_scenes"],
            "rare_fde": r["minFDE_6"], "rare_mr": r["MR_6"]}
rows = []
for spec in specs:
    name, ckpt = spec.split("=", 1)
    m = metrics(os.path.join(out, name + ".json"))
    rows.append((name, ckpt, m))
lf = metrics(os.path.join(out, "lane-following.json"))
score = lambda m: ((m["mr"] + m["rare_mr"]) / 2, m["fde"])
chosen = min(rows, key=lambda r: score(r[2]))
lines = [f"## Model selection (validation set `{val}`, {lf['n']} scenes, {lf['rare_n']} with a rare behaviour)", "",
         "Written by `tools/select_on_validation.sh`. Rule, fixed before the candidates were scored: the lowest "
         "mean of MR_6 overall and MR_6 on the rare-behaviour scenes, ties by minFDE_6. The held-out numbers "
         "above were not used for the choice.", "",
         "| candidate | checkpoint | minFDE_6 | MR_6 | rare minFDE_6 | rare MR_6 | chosen |", "|---|---|---|---|---|---|---|"]
for name, ckpt, m in rows:
    lines.append(f"| {name} | `{ckpt}` | {m['fde']:.2f} | {m['mr']:.3f} | {m['rare_fde']:.2f} | {m['rare_mr']:.3f} | "
                 f"{'**yes**' if name == chosen[0] else ''} |")
lines.append(f"| lane-following (baseline) | | {lf['fde']:.2f} | {lf['mr']:.3f} | {lf['rare_fde']:.2f} | {lf['rare_mr']:.3f} | |")
tmp = os.path.join(out, "selection.md.tmp")
open(tmp, "w").write("\n".join(lines) + "\n")
os.replace(tmp, os.path.join(out, "selection.md"))
print(chosen[0])
PY
