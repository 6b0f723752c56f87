#!/usr/bin/env python3
"""tools/ensemble_nms.py — an ensemble of predictions files (`cogdrive eval --save-predictions
P.json`), each track's modes pooled and reduced to K by probability-ordered non-maximum
suppression on the endpoints (docs/MODEL.md section 13: measured, not adopted).

  python3 tools/ensemble_nms.py OUT.json RADIUS_M pick|mean IN1.json IN2.json ...
  cogdrive eval --data DIR --predictions OUT.json --targets focal --json

Every input's probabilities are normalised and weighted 1 / (number of inputs that hold the
track). The most probable remaining mode is kept; every remaining mode whose endpoint lies
within RADIUS_M of its endpoint joins it (its probability is added; `mean`: the kept trajectory is the members'
probability-weighted mean, `pick`: the kept mode's own). Repeated until K modes (the first
input's K); fewer clusters are filled with the most probable suppressed modes at
probability 1e-6. The probabilities are normalised again.
"""
import json
import math
import os
import sys


def pool(tracks):
    """Every input's modes of one track as (probability, trajectory), the inputs weighted alike."""
    cand = []
    for t in tracks:
        total = sum(t["probabilities"])
        for p, traj in zip(t["probabilities"], t["trajectories"]):
            cand.append((p / total / len(tracks), traj))
    return cand


def main():
    out, radius, how = sys.argv[1], float(sys.argv[2]), sys.argv[3]
    if how not in ("pick", "mean") or len(sys.argv) < 5:
        sys.exit(__doc__)
    inputs = [json.load(open(f)) for f in sys.argv[4:]]
    result = {}
    for sid, tracks in inputs[0].items():
        result[sid] = {}
        for tid, first in tracks.items():
            k = len(first["probabilities"])
            members_of = [d[sid][tid] for d in inputs if tid in d.get(sid, {})]
            cand = pool(members_of)
            order = sorted(range(len(cand)), key=lambda i: -cand[i][0])
            alive = [True] * len(cand)
            picks, probs, trajs = [], [], []
            for i in order:
                if len(picks) >= k:
                    break
                if not alive[i]:
                    continue
                end = cand[i][1][-1]
                members = [j for j in order if alive[j] and math.dist(cand[j][1][-1], end) <= radius]
                w = sum(cand[j][0] for j in members)
                for j in members:
                    alive[j] = False
                picks.append(i)
                probs.append(w)
                if how == "mean":
                    steps = len(cand[i][1])
                    trajs.append([[sum(cand[j][0] * cand[j][1][s][c] for j in members) / w for c in (0, 1)]
                                  for s in range(steps)])
                else:
                    trajs.append(cand[i][1])
            for i in order:  # fewer clusters than K: the suppressed modes fill in
                if len(picks) >= k:
                    break
                if i not in picks:
                    picks.append(i)
                    probs.append(1e-6)
                    trajs.append(cand[i][1])
            total = sum(probs)
            result[sid][tid] = {"probabilities": [p / total for p in probs],
                                "trajectories": [[[round(x, 3) for x in pt] for pt in tr] for tr in trajs]}
    tmp = out + ".tmp"
    with open(tmp, "w") as f:
        json.dump(result, f)
    os.replace(tmp, out)


if __name__ == "__main__":
    main()
