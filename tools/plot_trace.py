#!/usr/bin/python3
"""Plot closed-loop runs from their trace.csv (written by `cogdrive sim` beside metrics.json):
speed, the filtered longitudinal acceleration and jerk the comfort metrics check (nuPlan's
bounds dashed), and the fallback cycles (marked on the speed panel).

Usage: tools/plot_trace.py OUT.png LABEL=PATH/trace.csv [LABEL=PATH/trace.csv ...]
"""
import csv
import os
import sys
import tempfile

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

# nuPlan's ego_is_comfortable bounds (sim/metrics.h ComfortThresholds).
MIN_LON_ACCEL, MAX_LON_ACCEL, MAX_ABS_LON_JERK = -4.05, 2.40, 4.13


def read(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    need = {"t_s", "v", "lon_accel", "lon_jerk", "fallback"}
    if not rows or not need <= set(rows[0]):
        sys.exit(f"{path}: not a cogdrive trace.csv (expected columns {sorted(need)})")
    return rows


def main(argv):
    if len(argv) < 2 or any("=" not in a for a in argv[1:]):
        sys.exit(__doc__)
    out = argv[0]
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for arg in argv[1:]:
        label, path = arg.split("=", 1)
        rows = read(path)
        t = [float(r["t_s"]) for r in rows]
        line, = axes[0].plot(t, [float(r["v"]) for r in rows], label=label)
        fb = [(float(r["t_s"]), float(r["v"])) for r in rows if r["fallback"] not in ("", "none")]
        if fb:
            axes[0].plot(*zip(*fb), "x", color=line.get_color(), label=f"{label}: fallback cycles")
        axes[1].plot(t, [float(r["lon_accel"]) for r in rows], color=line.get_color())
        axes[2].plot(t, [float(r["lon_jerk"]) for r in rows], color=line.get_color())
    for y in (MIN_LON_ACCEL, MAX_LON_ACCEL):
        axes[1].axhline(y, ls="--", color="grey", lw=0.8)
    for y in (-MAX_ABS_LON_JERK, MAX_ABS_LON_JERK):
        axes[2].axhline(y, ls="--", color="grey", lw=0.8)
    axes[0].set_ylabel("speed (m/s)")
    axes[1].set_ylabel("lon. accel. (m/s²)")
    axes[2].set_ylabel("lon. jerk (m/s³)")
    axes[2].set_xlabel("time (s since the log's start)")
    axes[0].legend(fontsize=8)
    axes[1].set_title("filtered as the comfort metrics are; nuPlan's bounds dashed", fontsize=9)
    fig.tight_layout()
    # Written to a temporary file and renamed: no half-written picture.
    fd, tmp = tempfile.mkstemp(suffix=".png", dir=os.path.dirname(os.path.abspath(out)))
    os.close(fd)
    fig.savefig(tmp, dpi=110)
    os.chmod(tmp, 0o644)
    os.replace(tmp, out)


if __name__ == "__main__":
    main(sys.argv[1:])
