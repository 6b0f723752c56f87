#!/usr/bin/env python3
"""tools/real_scene_table.py — the Markdown table of `cogdrive sim` runs on real scenes:
one row per (scene, start, variant) from OUT/*/*/metrics.json, then one per variant.
Times (cycle p50 / p99) depend on the machine; every other column does not.

  python3 tools/real_scene_table.py DIR [DIR ...]   # DIR: a `cogdrive sim --out` folder
"""
import glob
import json
import os
import statistics
import sys


def start_of(directory):
    cfg = json.load(open(os.path.join(directory, "config.json")))
    return cfg.get("start_s")


def logged_comfort(m):
    """The logged ego's comfort over the run's steps (metrics.json logged_comfort): yes, no,
    or – where it is not judged (the log ends within the margin of the run's end)."""
    c = m.get("logged_comfort", {}).get("comfortable")
    return "–" if c is None else ("yes" if c else "no")


def median(values):
    """The median (nan for none)."""
    values = list(values)
    return statistics.median(values) if values else float("nan")


def cycle_p99(runs):
    """The whole-cycle p99 over every cycle of the runs, ms (nan for none)."""
    times = sorted(t for m in runs for t in m["cycle_times_ms"])
    return times[min(len(times) - 1, int(round(0.99 * (len(times) - 1))))] if times else float("nan")


def main(dirs):
    rows = []
    for d in dirs:
        start = start_of(d)
        for f in sorted(glob.glob(os.path.join(d, "*", "*", "metrics.json"))):
            m = json.load(open(f))
            rows.append((m, start))
    print("| scene | start (s) | forecasts + planner | progress × log | at-fault | collisions (not at fault) "
          "| fallback cycles | unverified | comfortable | logged AV comfortable | cycle p50 / p99 (ms) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    undriven = [(m, start) for m, start in rows if m.get("no_reference")]
    rows = [(m, start) for m, start in rows if not m.get("no_reference")]
    for m, start in rows:
        faults = sum(c["at_fault"] for c in m["collisions"])
        other = len(m["collisions"]) - faults
        ratio = m["progress_ratio"] if m["progress_ratio"] is not None else float("nan")
        print(f"| {m['scenario_id'][:8]} | {start:.1f} | {m['predictor']} + {m['planner']} | "
              f"{ratio:.2f} ({m['progress_m']:.1f} / {m['logged_progress_m']:.1f} m) | {faults} | {other} | "
              f"{m['fallbacks']}/{m['cycles']} | {m['unverified_fallbacks']} | "
              f"{'yes' if m['comfort']['comfortable'] else 'no'} | {logged_comfort(m)} | "
              f"{m['cycle_ms']['p50']:.1f} / {m['cycle_ms']['p99']:.1f} |")
    print()
    print("| forecasts + planner | agents | runs | runs ≥ 0.8 × log | median × log | at-fault runs "
          "| stopped_ego / rear collisions | of which by a reactive agent | min TTC < 0.95 s | fallback cycles "
          "| unverified | comfortable | logged AV comfortable (judged) | cycle p99 (ms, all cycles) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    groups = {}
    for m, _ in rows:
        groups.setdefault((f"{m['predictor']} + {m['planner']}", m.get("agents", "log")), []).append(m)
    for name, ms in groups.items():
        ratios = [m["progress_ratio"] for m in ms if m["progress_ratio"] is not None]
        mid = median(ratios)
        cycles = sum(m["cycles"] for m in ms)
        fb = sum(m["fallbacks"] for m in ms)
        p99 = cycle_p99(ms)
        behind = sum(c["kind"] in ("stopped_ego", "rear") for m in ms for c in m["collisions"])
        by_agent = sum(c.get("agent_fault", False) for m in ms for c in m["collisions"])
        ttc = sum(m["ttc_below_threshold_s"] > 0 for m in ms)
        print(f"| {name[0]} | {name[1]} | {len(ms)} | {sum(r >= 0.8 for r in ratios)} | {mid:.2f} | "
              f"{sum(m['at_fault_collision'] for m in ms)} | {behind} | {by_agent} | {ttc} | {100.0 * fb / cycles:.1f} % | "
              f"{sum(m['unverified_fallbacks'] for m in ms)} | {sum(m['comfort']['comfortable'] for m in ms)}/{len(ms)} | "
              f"{sum(logged_comfort(m) == 'yes' for m in ms)}/{sum(logged_comfort(m) != '–' for m in ms)} | {p99:.1f} |")

    for m, start in undriven:
        print(f"\nnot driven: {m['scenario_id'][:8]} from {start:.1f} s, {m['predictor']} + {m['planner']}: "
              f"no reference ({m['no_reference']})")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
