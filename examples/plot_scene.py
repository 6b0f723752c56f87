"""Read a real scene and plot it with matplotlib: lanes, crossings, every agent's history and
the CogDrive forecast of the focal agent.

    PYTHONPATH=build/python python3 examples/plot_scene.py ../shared/data/av2/<scenario> out/scene.png
"""
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import cogdrive  # noqa: E402

scene = cogdrive.load_scenario(sys.argv[1])
out = pathlib.Path(sys.argv[2] if len(sys.argv) > 2 else "scene.png")
out.parent.mkdir(parents=True, exist_ok=True)
t = scene.num_observed - 1
fig, ax = plt.subplots(figsize=(8, 8))
for left, right in zip(scene.map.left_boundaries, scene.map.right_boundaries):
    ax.plot(left[:, 0], left[:, 1], color="0.8", lw=0.8)
    ax.plot(right[:, 0], right[:, 1], color="0.8", lw=0.8)
for crossing in scene.map.crossings:
    for edge in crossing:
        ax.plot(edge[:, 0], edge[:, 1], color="tab:olive", lw=1)
history = scene.positions[:, : t + 1]
for i, track in enumerate(scene.track_ids):
    ax.plot(history[i, :, 0], history[i, :, 1], color="tab:blue", lw=1, alpha=0.5)
now = scene.positions[:, t]
ax.scatter(now[:, 0], now[:, 1], s=8, color="tab:blue")
forecast = cogdrive.Predictor("cogdrive").predict(scene, tracks=[scene.focal_track_id])
for k, p in enumerate(forecast.probabilities):
    mode = forecast.trajectories[0, k]
    ax.plot(mode[:, 0], mode[:, 1], color="tab:orange", lw=1 + 4 * p, alpha=0.3 + 0.7 * p / forecast.probabilities.max())
truth = scene.positions[scene.index_of(scene.focal_track_id), t + 1 :]
ax.plot(truth[:, 0], truth[:, 1], "k--", lw=1, label="focal: logged future")
centre = now[scene.index_of(scene.focal_track_id)]
ax.set_xlim(centre[0] - 50, centre[0] + 50)
ax.set_ylim(centre[1] - 50, centre[1] + 50)
ax.set_aspect("equal")
ax.set_title(f"{scene.id[:8]}: CogDrive K={len(forecast.probabilities)} forecast of the focal agent")
ax.legend(loc="upper right")
fig.savefig(out, dpi=100)
print(f"wrote {out}: {len(scene.track_ids)} tracks, {len(scene.map.lane_ids)} lanes, "
      f"best mode p={forecast.probabilities.max():.2f}, finite={np.isfinite(forecast.trajectories).all()}")
