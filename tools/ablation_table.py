#!/usr/bin/env python3
"""tools/ablation_table.py — the full-budget ablations of tools/ablation_six_stages.sh beside
the shipped model (its card's scores on the same sets): per row, held-out focal and scored
tracks and the real AV2 scenes, minFDE_6 / MR_6, with the calibration keys of `eval --json`.

  python3 tools/ablation_table.py [--prefix full6]      # docs/MODEL.md section 12
"""
import json
import sys

SETS = [("eval", "heldout"), ("heldout_scored", "heldout_scored"), ("av2", "av2"), ("av2_scored", "av2_scored")]
ROWS = ["full", "full_seed2", "no_modality_queries", "no_lmode"]


def cells(d):
    return f"{d['minFDE_6']:.2f} / {d['MR_6']:.3f}"


def main():
    prefix = sys.argv[2] if sys.argv[1:2] == ["--prefix"] else "full6"
    card = json.load(open("models/cogdrive.card.json"))["eval"]
    print("| row | held-out focal | p_best / ece / brier − minFDE | held-out scored | AV2 focal (4) | AV2 scored (25) |")
    print("|---|---|---|---|---|---|")

    def line(name, get):
        try:
            d = [get(key, card_key) for key, card_key in SETS]
        except (OSError, KeyError):
            print(f"| {name} | not run | | | | |")
            return
        h = d[0]
        cal = f"{h.get('mean_p_best_6', float('nan')):.3f} / {h.get('ece_6', float('nan')):.3f} / " \
              f"{h['brier_minFDE_6'] - h['minFDE_6']:.2f}"
        print(f"| {name} | {cells(h)} | {cal} | {cells(d[1])} | {cells(d[2])} | {cells(d[3])} |")

    line("shipped model (the full lineage, its card)", lambda key, ck: card[ck]["model"])
    for row in ROWS:
        path = lambda key, ck, row=row: json.load(open(f"out/exp/{prefix}_{row}.{key}.json"))
        line(row, path)
    line("lane-following", lambda key, ck: card[ck]["lane-following"])


if __name__ == "__main__":
    main()
