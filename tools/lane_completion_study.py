#!/usr/bin/env python3
"""tools/lane_completion_study.py — would lane-following routes fill the model's gaps?

For every target track, the shipped model's six modes with one change per setting (THR, M):
the M least probable model modes are replaced by the M most probable lane-following modes
whose endpoint is more than THR metres from every model mode's endpoint (the replaced
mode's probability is kept, so the probabilities still sum to 1). Prints minFDE_6,
brier-minFDE_6 and MR_6 (2 m) for the model, lane-following and each setting, per target
set. Targets as `cogdrive eval --targets`: focal; scored (AV2 SCORED and FOCAL; generated
scenes: every track valid over the whole window). Prediction at the last observed step.
docs/MODEL.md section 7 has the study and its numbers.

  /usr/bin/python3 tools/lane_completion_study.py DATA [--scenes N] [--settings 1:1,4:2]
"""
import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "build", "python"))
import cogdrive  # noqa: E402


def targets(scene, kind):
    valid = np.asarray(scene.valid)
    obs = scene.num_observed - 1
    out = []
    for i, track in enumerate(scene.track_ids):
        if not (valid[i, obs] and valid[i, -1]):
            continue
        if kind == "focal" and track != scene.focal_track_id:
            continue
        if kind == "scored":
            if scene.source == "av2":
                if scene.categories[i] not in ("scored", "focal"):
                    continue
            elif not valid[i].all():
                continue
        out.append(track)
    return out


def complete(model_traj, model_p, lane_traj, lane_p, thr, m):
    traj = model_traj.copy()
    replace = list(np.argsort(model_p))
    used = 0
    for j in np.argsort(-lane_p):
        if used >= m:
            break
        if np.linalg.norm(traj[:, -1] - lane_traj[j, -1], axis=-1).min() < thr:
            continue
        traj[replace[used]] = lane_traj[j]
        used += 1
    return traj


def scores(traj, p, truth):
    fde = np.linalg.norm(traj[:, -1] - truth[-1], axis=-1)
    k = int(np.argmin(fde))
    return fde[k], fde[k] + (1 - p[k]) ** 2, fde[k] > 2.0


def per_agent(forecast):
    p = np.asarray(forecast.agent_probabilities)
    if p.size == 0:
        p = np.tile(np.asarray(forecast.probabilities), (len(forecast.track_ids), 1))
    return {t: i for i, t in enumerate(forecast.track_ids)}, np.asarray(forecast.trajectories), p


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("data")
    ap.add_argument("--scenes", type=int, default=0, help="first N scenes (0: all)")
    ap.add_argument("--settings", default="1:1,2:1,4:1,4:2", help="THR:M,...")
    args = ap.parse_args()
    settings = [(float(a), int(b)) for a, b in (s.split(":") for s in args.settings.split(","))]
    model = cogdrive.Predictor("cogdrive", threads=2)
    lanes = cogdrive.Predictor("lane-following", threads=2)
    names = ["cogdrive", "lane-following"] + [f"completed {t:g} m, {m}" for t, m in settings]
    results = {kind: {n: [] for n in names} for kind in ("focal", "scored")}
    for n, scene in enumerate(cogdrive.iter_scenarios(args.data)):
        if args.scenes and n >= args.scenes:
            break
        ids = targets(scene, "scored")
        ids += [t for t in targets(scene, "focal") if t not in ids]
        if not ids:
            continue
        step = scene.num_observed - 1
        im, tm, pm = per_agent(model.predict(scene, step, tracks=ids))
        il, tl, pl = per_agent(lanes.predict(scene, step, tracks=ids))
        positions = np.asarray(scene.positions)
        for kind in ("focal", "scored"):
            for track in targets(scene, kind):
                truth = positions[scene.index_of(track), step + 1:step + 1 + tm.shape[2]]
                a, b = im[track], il[track]
                r = results[kind]
                r["cogdrive"].append(scores(tm[a], pm[a], truth))
                r["lane-following"].append(scores(tl[b], pl[b], truth))
                for (thr, m), name in zip(settings, names[2:]):
                    r[name].append(scores(complete(tm[a], pm[a], tl[b], pl[b], thr, m), pm[a], truth))
    for kind, table in results.items():
        print(f"\n{args.data}, {kind} tracks")
        print("| forecast | tracks | minFDE_6 | brier-minFDE_6 | MR_6 |\n|---|---|---|---|---|")
        for name, rows in table.items():
            if rows:
                v = np.asarray(rows, dtype=float)
                print(f"| {name} | {len(v)} | {v[:, 0].mean():.3f} | {v[:, 1].mean():.3f} | {v[:, 2].mean():.3f} |")


if __name__ == "__main__":
    main()
