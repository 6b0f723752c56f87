#!/usr/bin/env python3
"""tools/study_table.py — the Markdown table of tools/train_study.sh's rows (docs/MODEL.md,
README): held-out focal metrics of every finished row out/exp/study_*.eval.json, overall, on
the yield-or-aggressive scenes and on the rare-behaviour scenes, with the parameter count
and training time from the row's training log.

  python3 tools/study_table.py [--prefix studyN] [ROW ...]   # default: every finished row
"""
import glob
import json
import os
import re
import sys

WHAT = {
    "full": "shipped config",
    "full_seed2": "shipped config, train.seed 2 (row-to-row noise)",
    "no_modality_queries": "without modality-guided queries (query = anchor_k + F_a)",
    "no_lmode": "without Lmode (loss.mode_weight 0)",
    "no_modality_queries_no_lmode": "without both",
    "width32": "width 32",
    "width96": "width 96",
    "no_route": "k nearest tokens only (no route lane edges)",
}


def train_info(name):
    params, wall = "–", "–"
    try:
        text = open(f"out/exp/{name}.train.log").read()
    except OSError:
        return params, wall
    m = re.search(r"training (\d+) parameters", text)
    if m:
        params = f"{int(m.group(1)) / 1e3:.0f} k"
    # one "trained steps A..B ... in T (R scenes/s)" line per segment (a resumed row has several)
    segments = re.findall(r"in (\S+) \(([\d.]+) scenes/s\)", text)
    if len(segments) == 1:
        wall = f"{segments[0][0]} ({segments[0][1]}/s)"
    elif segments:
        total = sum(seconds(t) for t, _ in segments)
        wall = f"{int(total // 60)}m{int(total % 60):02d}s in {len(segments)} segments"
    return params, wall


def seconds(text):
    """'1h02m03s' / '39m02s' / '52s' -> seconds."""
    return sum(float(v) * {"h": 3600, "m": 60, "s": 1}[u] for v, u in re.findall(r"([\d.]+)([hms])", text))


def main():
    args = sys.argv[1:]
    prefix = "study"
    if args[:1] == ["--prefix"]:
        prefix, args = args[1], args[2:]
    rows = args or [os.path.basename(p)[len(prefix) + 1:-len(".eval.json")]
                    for p in sorted(glob.glob(f"out/exp/{prefix}_*.eval.json"))]
    order = list(WHAT)
    rows.sort(key=lambda r: order.index(r) if r in order else len(order))
    print("| row | what | params | train wall (scenes/s) | minFDE_6 | MR_6 | minADE_6 | minFDE_1 | brier_6 "
          "| yield/aggr. minFDE_6 / MR_6 | rare behaviour minFDE_6 / MR_6 |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for row in rows:
        path = f"out/exp/{prefix}_{row}.eval.json"
        if not os.path.exists(path):
            print(f"| {row} | {WHAT.get(row, '')} | not run | | | | | | | | |")
            continue
        d = json.load(open(path))
        ya, tag = d["rare"]["yield_or_aggressive"], d["rare"]["tagged"]
        params, wall = train_info(f"{prefix}_{row}")
        print(f"| {row} | {WHAT.get(row, '')} | {params} | {wall} | {d['minFDE_6']:.2f} | {d['MR_6']:.3f} | "
              f"{d['minADE_6']:.2f} | {d['minFDE_1']:.2f} | {d['brier_minFDE_6']:.2f} | "
              f"{ya['minFDE_6']:.2f} / {ya['MR_6']:.3f} | {tag['minFDE_6']:.2f} / {tag['MR_6']:.3f} |")


if __name__ == "__main__":
    main()
