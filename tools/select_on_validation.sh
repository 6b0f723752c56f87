#!/usr/bin/env bash
# tools/select_on_validation.sh OUT_DIR VAL_DIR NAME=CHECKPOINT... — picks the model to ship
# among candidate checkpoints on a validation set that is neither the training nor the
# held-out test set (issue 7: the card's held-out numbers must not be the ones the choice
# was made on).
#   1. `cogdrive eval --json` of every candidate and of the lane-following baseline on
#      VAL_DIR into OUT_DIR/NAME.json (skipped when the JSON exists);
#   2. the rule, fixed before looking: RULE=mr (default; issue 7) the lowest mean of MR_6
#      overall and MR_6 on the rare-behaviour scenes, ties broken by minFDE_6; RULE=brier
#      (issue 14, where the probabilities are what changed) the lowest brier-minFDE_6 (AV2's
#      ranking metric: the best mode's error plus (1 - its probability)^2) among the
#      candidates whose minFDE_6 and MR_6 beat lane-following's, ece_6 and mean_p_best_6 shown;
#      TARGETS=scored (or all) scores every such track instead of the focal alone
#      (`eval --targets`), for a model judged on all the agents it forecasts;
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
TARGETS=${TARGETS:-focal}
mkdir -p "$OUT"
run_eval() {  # run_eval OUT_JSON ARGS...
  local out=$1; shift
  [ -f "$out" ] && return
  echo "select_on_validation: cogdrive eval $*" >&2
  nice -n 10 "$BIN" eval "$@" --targets "$TARGETS" --json --no-progress > "$out.tmp"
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
python3 - "$OUT" "$VAL" "${RULE:-mr}" "$TARGETS" "${names[@]}" <<'PY'
import json, os, sys
out, val, rule, targets, specs = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4], sys.argv[5:]
if rule not in ("mr", "brier"):
    sys.exit(f"select_on_validation: RULE={rule}: expected mr or brier")
def metrics(path):
    d = json.load(open(path))
    r = d["rare"]["tagged"]
    return {"n": d["num_scenes"], "fde": d["minFDE_6"], "mr": d["MR_6"], "rare_n": r["num_scenes"],
            "rare_fde": r["minFDE_6"], "rare_mr": r["MR_6"], "brier": d["brier_minFDE_6"],
            "ece": d.get("ece_6", float("nan")), "p_best": d.get("mean_p_best_6", float("nan"))}
rows = []
for spec in specs:
    name, ckpt = spec.split("=", 1)
    m = metrics(os.path.join(out, name + ".json"))
    rows.append((name, ckpt, m))
lf = metrics(os.path.join(out, "lane-following.json"))
if rule == "mr":
    text = ("the lowest mean of MR_6 overall and MR_6 on the rare-behaviour scenes, ties by minFDE_6")
    chosen = min(rows, key=lambda r: ((r[2]["mr"] + r[2]["rare_mr"]) / 2, r[2]["fde"]))
else:
    text = ("the lowest brier-minFDE_6 among the candidates whose minFDE_6 and MR_6 beat lane-following's "
            "(all candidates when none does)")
    ok = [r for r in rows if r[2]["fde"] < lf["fde"] and r[2]["mr"] < lf["mr"]] or rows
    chosen = min(ok, key=lambda r: r[2]["brier"])
lines = [f"## Model selection (validation set `{val}`, {lf['n']} scenes, {lf['rare_n']} with a rare behaviour, "
         f"targets: {targets})", "",
         f"Written by `tools/select_on_validation.sh`. Rule, fixed before the candidates were scored: {text}. "
         "The held-out numbers above were not used for the choice.", "",
         "| candidate | checkpoint | minFDE_6 | MR_6 | brier-minFDE_6 | ece_6 | mean p best | rare minFDE_6 | rare MR_6 | chosen |",
         "|---|---|---|---|---|---|---|---|---|---|"]
def row(name, ckpt, m, mark):
    return (f"| {name} | {ckpt} | {m['fde']:.2f} | {m['mr']:.3f} | {m['brier']:.2f} | {m['ece']:.3f} | {m['p_best']:.3f} | "
            f"{m['rare_fde']:.2f} | {m['rare_mr']:.3f} | {mark} |")
for name, ckpt, m in rows:
    lines.append(row(name, f"`{ckpt}`", m, "**yes**" if name == chosen[0] else ""))
lines.append(row("lane-following (baseline)", "", lf, ""))
tmp = os.path.join(out, "selection.md.tmp")
open(tmp, "w").write("\n".join(lines) + "\n")
os.replace(tmp, os.path.join(out, "selection.md"))
print(chosen[0])
PY
