#!/usr/bin/env python3
"""tools/other_egos.py — closed-loop runs from other drivers' seats: every moving vehicle of
the real Argoverse 2 scenes (not only the logged AV) becomes the ego in turn, planned by
`cogdrive sim` and judged against its own logged progress. Four scenes hold one AV each but
dozens of other drivers: this is the nearest thing here to "any other real scenario a user
gives" (issue 13; docs/PLANNER.md *Other drivers' seats*).

  python3 tools/other_egos.py OUT [--data DIR] [--starts 3.0 4.0 5.0] [--flags "SIM FLAGS"]
                              [--planner tree] [--list]

A track is an ego when it is a vehicle, not the scene's own ego, valid at every step of the
run (start to start + 6 s, or the log's end), and moving: at least 10 m along its logged
positions and a mean reported speed of at least 1.5 m/s over the run (a parked car whose
detection jumps covers metres in its positions but not in its speeds). Target speeds are the
real table's (DATA.md: 24520ce8 4 m/s, else 8). A run whose ego is on no lane of the map
(Argoverse 2 maps hold the lanes near the AV's route) is reported as not driven.
A run already in OUT (its metrics.json) is kept: delete it to rerun. Needs the Python
package (build/python, `make build`) and numpy; COGDRIVE_BIN picks the binary.
"""
import argparse
import glob
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "build", "python"))

SPEEDS = "24520ce8=4,f4eaa49a=8,08a8b0c9=8,624a047f=8,*=8"  # tools/real_scene_table.sh
DURATION_S = 6.0
MIN_PATH_M = 10.0
MIN_MEAN_SPEED_MPS = 1.5


def egos(data, starts):
    """(scene folder, scene id, track id, start) of every moving vehicle, scene by scene."""
    try:
        import numpy as np
        import cogdrive
    except ImportError as e:
        sys.exit(f"other_egos: {e}: needs numpy and the Python package in {os.path.join(ROOT, 'build', 'python')} "
                 "(`make build`; run it with the python3 that has numpy, e.g. /usr/bin/python3)")
    if not os.path.isdir(data):
        sys.exit(f"other_egos: {data}: no such folder of Argoverse 2 scenes (--data)")
    out = []
    for folder in sorted(glob.glob(os.path.join(data, "*"))):
        if not os.path.isdir(folder):
            continue
        try:
            sc = cogdrive.load_scenario(folder)
        except cogdrive.Error as e:  # a bad file: named, skipped, as `cogdrive sim` skips it
            print(f"other_egos: skipped {folder}: {e}", file=sys.stderr)
            continue
        for i, tid in enumerate(sc.track_ids):
            if sc.object_types[i] != "vehicle" or tid == sc.ego_track_id:
                continue
            for start in starts:
                s = int(round(start / sc.dt_s))
                e = min(sc.num_timesteps - 1, s + int(round(DURATION_S / sc.dt_s)))
                if s >= e or not sc.valid[i, s:e + 1].all():
                    continue
                path = float(np.linalg.norm(np.diff(sc.positions[i, s:e + 1], axis=0), axis=1).sum())
                speed = float(np.linalg.norm(sc.velocities[i, s:e + 1], axis=1).mean())
                if path >= MIN_PATH_M and speed >= MIN_MEAN_SPEED_MPS:
                    out.append((folder, sc.id, tid, start))
    return out


def run_name(scene_id, tid, start):
    return f"{scene_id[:8]}_{tid}_{start:.1f}"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out")
    ap.add_argument("--data", default=os.path.join(ROOT, "..", "shared", "data", "av2"))
    ap.add_argument("--starts", type=float, nargs="+", default=[3.0, 4.0, 5.0])
    ap.add_argument("--flags", default="", help="more `cogdrive sim` flags, e.g. \"--config F\"")
    ap.add_argument("--planner", default="tree", help="cogdrive sim --planner (a comma list runs each)")
    ap.add_argument("--list", action="store_true", help="only list the egos")
    a = ap.parse_args()
    chosen = egos(a.data, a.starts)
    if a.list:
        for _, sid, tid, start in chosen:
            print(run_name(sid, tid, start))
        return
    binary = os.environ.get("COGDRIVE_BIN", os.path.join(ROOT, "build", "bin", "cogdrive"))
    os.makedirs(a.out, exist_ok=True)
    for n, (folder, sid, tid, start) in enumerate(chosen, 1):
        dest = os.path.join(a.out, run_name(sid, tid, start))
        if glob.glob(os.path.join(dest, "*", "*", "metrics.json")):
            continue
        print(f"[{n}/{len(chosen)}] {run_name(sid, tid, start)}", file=sys.stderr, flush=True)
        cmd = [binary, "sim", folder, "--ego", tid, "--start", f"{start}", "--planner", a.planner,
               "--target-speed", SPEEDS, "--pictures", "0", "--no-progress", "--out", dest + ".tmp"] + a.flags.split()
        with open(dest + ".log", "w") as log:
            if subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT).returncode != 0:
                sys.exit(f"other_egos: {' '.join(cmd)} failed: see {dest}.log")
        os.replace(dest + ".tmp", dest)
    table(a.out)


def table(out):
    """One line per run and one per variant, the real table's columns."""
    sys.path.insert(0, HERE)
    from planner_study import real_row  # the study's columns, one place
    by_variant = {}
    for f in sorted(glob.glob(os.path.join(out, "*", "*", "*", "metrics.json"))):
        m = json.load(open(f))
        by_variant.setdefault(f"{m['predictor']} + {m['planner']}", []).append((f.split(os.sep)[-4], m))
    print("| run (scene_ego_start) | forecasts + planner | progress × log | at-fault | fallback cycles | unverified | comfortable |")
    print("|---|---|---|---|---|---|---|")
    for variant, runs in by_variant.items():
        for name, m in runs:
            if m.get("no_reference"):
                print(f"| {name} | {variant} | not driven: {m['no_reference']} | | | | |")
                continue
            print(f"| {name} | {variant} | {m['progress_ratio']:.2f} ({m['progress_m']:.1f} / "
                  f"{m['logged_progress_m']:.1f} m) | {int(bool(m['at_fault_collision']))} | "
                  f"{m['fallbacks']}/{m['cycles']} | {m['unverified_fallbacks']} | "
                  f"{'yes' if m['comfort']['comfortable'] else 'no'} |")
    print()
    for variant, runs in by_variant.items():
        driven = [m for _, m in runs if not m.get("no_reference")]
        print(f"{variant}: {len(driven)} runs ({len(runs) - len(driven)} not driven); runs >= 0.8 x log / "
              f"median x / at-fault runs / fallback cycles / unverified / comfortable: {real_row(driven)}")


if __name__ == "__main__":
    main()
