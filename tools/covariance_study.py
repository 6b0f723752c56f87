#!/usr/bin/env python3
"""tools/covariance_study.py — the best mode's covariance as the planner reads it.

For each model (a checkpoint, or a predictor name) and the focal track of every scene in DATA
(prediction at the last observed step): the best (minFDE) mode's covariance Σ against the
true future, per step. Prints the share of true points inside the 1σ / 2σ ellipse at 3 s and
6 s, the Gaussian NLL of the true point under (mean, Σ) averaged over steps and tracks (a
proper score of Σ read as a Gaussian, which is how the planner's back-off reads it), and the
ellipse size (det Σ)^(1/4) in metres at 3 s and 6 s. docs/MODEL.md section 8.

  /usr/bin/python3 tools/covariance_study.py DATA MODEL [MODEL ...]
"""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "build", "python"))
sys.path.insert(0, os.path.dirname(__file__))
import cogdrive  # noqa: E402
from lane_completion_study import targets  # noqa: E402


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__.strip().splitlines()[-1].strip())
    data = sys.argv[1]
    for model in sys.argv[2:]:
        predictor = cogdrive.Predictor(model, threads=1)
        in1, in2, nll, size = [], [], [], []
        for scene in cogdrive.iter_scenarios(data):
            ids = targets(scene, "focal")
            if not ids:
                continue
            step = scene.num_observed - 1
            f = predictor.predict(scene, step, tracks=ids)
            traj, cov = np.asarray(f.trajectories)[0], np.asarray(f.covariances)[0]
            truth = np.asarray(scene.positions)[scene.index_of(ids[0]), step + 1:step + 1 + traj.shape[1]]
            k = int(np.argmin(np.linalg.norm(traj[:, -1] - truth[-1], axis=-1)))
            err, sigma = truth - traj[k], cov[k]
            d2 = np.einsum("ti,tij,tj->t", err, np.linalg.inv(sigma), err)
            det = np.linalg.det(sigma)
            in1.append(d2 <= 1.0)
            in2.append(d2 <= 4.0)
            nll.append(0.5 * d2 + 0.5 * np.log(det) + np.log(2 * np.pi))
            size.append(det ** 0.25)
        in1, in2, nll, size = map(np.asarray, (in1, in2, nll, size))
        at = {"3 s": 29, "6 s": min(59, in1.shape[1] - 1)}
        cover = ", ".join(f"at {name} {100 * in1[:, i].mean():.1f} / {100 * in2[:, i].mean():.1f} %" for name, i in at.items())
        sizes = ", ".join(f"{name} {size[:, i].mean():.2f} m" for name, i in at.items())
        print(f"{model}: {len(nll)} tracks; coverage 1σ / 2σ {cover}; Gaussian NLL {nll.mean():.3f}; ellipse size {sizes}")


if __name__ == "__main__":
    main()
