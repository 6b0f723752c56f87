#!/usr/bin/env python3
"""Where the slow closed-loop cycles' time goes, from the timing.csv files `cogdrive sim`
writes beside each run's metrics.json (docs/SIM.md).

Usage: tools/slow_cycles.py SIM_OUT [SIM_OUT ...] [--top N] [--over MS]

Prints the N slowest cycles (default 10) of every run under the folders, each with its
run (the scene's folder), variant, step and the split of its wall time (ms): the forecast, the plan and,
inside the plan, the QP solves, the setup, the checks and the rest (linearisation, line
search, initial guesses); then, over the cycles slower than MS (default 25), the mean of
each part. Wall times depend on the machine and its load: compare runs made side by side.
"""
import argparse
import csv
import os
import sys

PARTS = ("predict_ms", "plan_ms", "qp_ms", "setup_ms", "check_ms")


def read_cycles(folders):
    cycles = []
    for top in folders:
        if not os.path.isdir(top):
            sys.exit(f"{top}: not a folder")
        for root, _, files in os.walk(top):
            if "timing.csv" not in files:
                continue
            path = os.path.join(root, "timing.csv")
            variant = os.path.basename(root)
            # The scene folder (its id cut to 8 characters) under the folders between it and
            # `top` (e.g. start_3.0/f4eaa49a): one scene from several start times stays apart.
            where, scene = os.path.split(os.path.relpath(os.path.dirname(root), top))
            scene = os.path.join(where, scene[:8])
            with open(path, newline="") as f:
                reader = csv.DictReader(f)
                need = {"step", "cycle_ms", "qp_iterations", "qp_rows", *PARTS}
                if not need <= set(reader.fieldnames or []):
                    sys.exit(f"{path}: not a cogdrive timing.csv (expected columns {sorted(need)})")
                for row in reader:
                    c = {k: float(row[k]) for k in ("cycle_ms", *PARTS)}
                    c["rest_ms"] = c["plan_ms"] - c["qp_ms"] - c["setup_ms"] - c["check_ms"]
                    c.update(scene=scene, variant=variant, step=int(row["step"]),
                             qp_iterations=int(row["qp_iterations"]), qp_rows=int(row["qp_rows"]))
                    cycles.append(c)
    return cycles


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folders", nargs="+")
    ap.add_argument("--top", type=int, default=10)
    ap.add_argument("--over", type=float, default=25.0)
    a = ap.parse_args()
    cycles = read_cycles(a.folders)
    if not cycles:
        sys.exit(f"no timing.csv under {', '.join(a.folders)} (written by `cogdrive sim`)")
    cycles.sort(key=lambda c: (-c["cycle_ms"], c["scene"], c["variant"], c["step"]))
    print("| run | variant | step | cycle | forecast | plan | QP | setup | checks | rest | QP iterations | QP rows |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for c in cycles[:a.top]:
        print(f"| {c['scene']} | {c['variant']} | {c['step']} | {c['cycle_ms']:.1f} | {c['predict_ms']:.1f} | "
              f"{c['plan_ms']:.1f} | {c['qp_ms']:.1f} | {c['setup_ms']:.1f} | {c['check_ms']:.1f} | "
              f"{c['rest_ms']:.1f} | {c['qp_iterations']} | {c['qp_rows']} |")
    slow = [c for c in cycles if c["cycle_ms"] > a.over]
    if not slow:
        print(f"\nno cycle over {a.over:g} ms of {len(cycles)}")
        return
    mean = {k: sum(c[k] for c in slow) / len(slow) for k in ("cycle_ms", "predict_ms", "plan_ms", "qp_ms",
                                                           "setup_ms", "check_ms", "rest_ms")}
    print(f"\n{len(slow)} of {len(cycles)} cycles over {a.over:g} ms; their mean (ms): cycle {mean['cycle_ms']:.1f} = "
          f"forecast {mean['predict_ms']:.1f} + plan {mean['plan_ms']:.1f} (QP {mean['qp_ms']:.1f}, setup "
          f"{mean['setup_ms']:.1f}, checks {mean['check_ms']:.1f}, rest {mean['rest_ms']:.1f}) + "
          f"{mean['cycle_ms'] - mean['predict_ms'] - mean['plan_ms']:.1f} other")


if __name__ == "__main__":
    main()
