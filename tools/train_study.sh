#!/usr/bin/env bash
# tools/train_study.sh — the matched-budget study behind the shipped model (issue 7): the
# shipped config (configs/cogdrive_cpu.json) retrained for STEPS steps (default 3000, a
# fraction of the shipped run, so that every row fits one session on 2 cores) with one change
# per row, each scored by `cogdrive eval` on the whole held-out set out/shipped/heldout.
#
#   bash tools/train_study.sh            # every row not yet done (a row is done when
#                                        # out/exp/study_NAME.eval.json exists)
#   ROWS="full no_lmode" bash tools/train_study.sh
#
# Rows: full (the shipped config) and full_seed2 (the same with another seed: the noise of
# one row), ablations no_modality_queries / no_lmode / both, the
# features choice no_route (k nearest tokens only), and the sizes width32 / width96.
# Data: `bash tools/train_shipped.sh` makes out/shipped. Results: out/exp/study_*.eval.json
# (STEPS=N: out/exp/studyN_*), summarised by `python3 tools/study_table.py [--prefix studyN]`.
set -euo pipefail
cd "$(dirname "$0")/.."
STEPS=${STEPS:-3000}
# rows of another budget get their own names: study_NAME at 3000 steps, studySTEPS_NAME else
PREFIX=study; [ "$STEPS" = 3000 ] || PREFIX=study$STEPS
export BASE=configs/cogdrive_cpu.json HELDOUT=${HELDOUT:-out/shipped/heldout}
declare -A OVERRIDES=(
  [full]='{}'
  [full_seed2]='{"train.seed": 2}'
  [no_modality_queries]='{"model.modality_queries": false}'
  [no_lmode]='{"loss.mode_weight": 0.0}'
  [no_modality_queries_no_lmode]='{"model.modality_queries": false, "loss.mode_weight": 0.0}'
  [no_route]='{"features.route_lane_neighbors": 0}'
  [width32]='{"model.hidden": 32}'
  [width96]='{"model.hidden": 96}'
)
ROWS=${ROWS:-"full no_modality_queries no_lmode no_modality_queries_no_lmode width32 width96 no_route"}
for row in $ROWS; do
  [ -n "${OVERRIDES[$row]+x}" ] || { echo "train_study: unknown row $row (rows: ${!OVERRIDES[*]})" >&2; exit 1; }
  if [ -f "out/exp/${PREFIX}_$row.eval.json" ]; then echo "train_study: have ${PREFIX}_$row"; continue; fi
  nice -n 10 bash tools/train_quick_experiment.sh "${PREFIX}_$row" "$STEPS" "${OVERRIDES[$row]}"
done
