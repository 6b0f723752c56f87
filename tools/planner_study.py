#!/usr/bin/env python3
"""tools/planner_study.py — one Markdown row per benchmark of a planner lever study
(tools/planner_study.sh): the tree + model runs of the real log / idm / other-start tables,
of other drivers' seats (tools/other_egos.py) and of the generated scenes, in the columns of
docs/PLANNER.md's lever tables.

  python3 tools/planner_study.py DIR [DIR ...]   # DIR: a planner_study.sh output folder

Real: runs >= 0.8 x log / median x log / at-fault runs / fallback cycles / unverified
cycles / comfortable runs / whole-cycle p99 (ms, all cycles; machine-dependent).
Generated: at-fault runs / fallback cycles / unverified cycles / comfortable / mean
progress. Every column but the p99 is deterministic (the work budget).
"""
import glob
import json
import os
import sys

from real_scene_table import cycle_p99, median  # tools/, beside this script


def tree_runs(folder, predictor="cogdrive"):
    runs = []
    for f in sorted(glob.glob(os.path.join(folder, "**", "metrics.json"), recursive=True)):
        m = json.load(open(f))
        if m.get("planner") == "tree" and m.get("predictor") == predictor and not m.get("no_reference"):
            runs.append(m)
    return runs


def real_row(runs):
    ratios = [m["progress_ratio"] for m in runs if m["progress_ratio"] is not None]
    cycles = sum(m["cycles"] for m in runs) or 1
    return (f"{sum(r >= 0.8 for r in ratios)}/{len(runs)} / {median(ratios):.2f} / "
            f"{sum(bool(m['at_fault_collision']) for m in runs)} / "
            f"{100.0 * sum(m['fallbacks'] for m in runs) / cycles:.1f} % / "
            f"{sum(m['unverified_fallbacks'] for m in runs)} / "
            f"{sum(bool(m['comfort']['comfortable']) for m in runs)}/{len(runs)}")


def generated_row(runs):
    cycles = sum(m["cycles"] for m in runs) or 1
    n = len(runs) or 1
    return (f"{sum(bool(m['at_fault_collision']) for m in runs)} / "
            f"{100.0 * sum(m['fallbacks'] for m in runs) / cycles:.2f} % / "
            f"{sum(m['unverified_fallbacks'] for m in runs)} / "
            f"{100.0 * sum(bool(m['comfort']['comfortable']) for m in runs) / n:.1f} % / "
            f"{sum(m['progress_m'] for m in runs) / n:.2f} m ({len(runs)} runs)")


def main(dirs):
    print("| study | real log | p99 (ms) | real idm | other starts | other egos | generated |")
    print("|---|---|---|---|---|---|---|")
    for d in dirs:
        cells = []
        log = tree_runs(os.path.join(d, "log"))
        cells += [real_row(log) if log else "", f"{cycle_p99(log):.1f}" if log else ""]
        for part in ("idm", "other", "egos"):
            runs = tree_runs(os.path.join(d, part))
            cells.append(real_row(runs) if runs else "")
        gen = tree_runs(os.path.join(d, "generated"))
        cells.append(generated_row(gen) if gen else "")
        print(f"| {os.path.basename(os.path.normpath(d))} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
