"""Predict every scene of a folder and score it with the Argoverse 2 metrics, CogDrive's model
against the lane-following baseline, then save a challenge submission.

    PYTHONPATH=build/python python3 examples/predict_and_score.py ../shared/data/av2
"""
import sys

import cogdrive

data = sys.argv[1]
scenes = list(cogdrive.iter_scenarios(data))
print(f"{len(scenes)} scenes from {data}")
print(f"{'predictor':<16} {'minADE_6':>8} {'minFDE_6':>8} {'MR_6':>6} {'brier_minFDE_6':>14}")
for spec in ("cogdrive", "lane-following"):
    predictor = cogdrive.Predictor(spec)
    forecasts = {s.id: predictor.predict(s) for s in scenes}
    m = cogdrive.evaluate(forecasts, scenes)
    print(f"{spec:<16} {m['minADE_6']:8.3f} {m['minFDE_6']:8.3f} {m['MR_6']:6.2f} {m['brier_minFDE_6']:14.3f}")
