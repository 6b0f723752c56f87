"""tools/planner_study.py against hand-computed rows: the tree + model runs only, the real
columns (>= 0.8 x, median, at-fault, fallback share, unverified, comfortable, p99), other
drivers' seats and the generated ones. tools/ensemble_nms.py against a hand-computed pooling; tools/slow_cycles.py
against hand-summed cycles; tools/sharpness_bound.py against the two-mode layouts by hand."""
import json
import os
import subprocess
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")


def write_run(folder, name, **m):
    run = {"planner": "tree", "predictor": "cogdrive", "no_reference": "", "progress_ratio": None,
           "at_fault_collision": False, "cycles": 60, "fallbacks": 0, "unverified_fallbacks": 0,
           "comfort": {"comfortable": True}, "cycle_times_ms": [1.0], "progress_m": 0.0}
    run.update(m)
    d = os.path.join(folder, name, f"{run['predictor']}+{run['planner']}")
    os.makedirs(d)
    with open(os.path.join(d, "metrics.json"), "w") as f:
        json.dump(run, f)


def test_rows_by_hand(tmp_path):
    study = tmp_path / "lever"
    log = str(study / "log" / "start_3.0")
    write_run(log, "a", progress_ratio=1.2, cycles=60, fallbacks=3, unverified_fallbacks=1,
              cycle_times_ms=[10.0, 20.0])
    write_run(log, "b", progress_ratio=0.5, at_fault_collision=True, cycles=40, fallbacks=2,
              comfort={"comfortable": False}, cycle_times_ms=[30.0])
    # Not counted: another planner, another predictor, an undriven run.
    write_run(log, "c", planner="single-mode", progress_ratio=0.1, at_fault_collision=True)
    write_run(log, "d", predictor="lane-following", progress_ratio=0.1)
    write_run(log, "e", no_reference="off the map", progress_ratio=0.1)
    # Other drivers' seats (tools/other_egos.py's layout: run / scene / variant).
    write_run(str(study / "egos" / "s_1_3.0"), "s", progress_ratio=0.9, cycles=50, fallbacks=5)
    gen = str(study / "generated")
    write_run(gen, "g1", at_fault_collision=True, cycles=50, fallbacks=1, unverified_fallbacks=2,
              progress_m=10.0)
    write_run(gen, "g2", cycles=50, comfort={"comfortable": False}, progress_m=20.0)
    out = subprocess.run([sys.executable, os.path.join(ROOT, "tools", "planner_study.py"), str(study)],
                         check=True, capture_output=True, text=True).stdout
    row = out.strip().splitlines()[-1]
    # 1 of 2 runs >= 0.8 x; median (0.5 + 1.2) / 2; 5 of 100 cycles; p99 of [10, 20, 30] is 30;
    # no idm or other-start runs; other egos: 1 of 1 >= 0.8 x, 5 of 50 cycles; generated: 1 of
    # 100 cycles, 1 of 2 comfortable, 15 m.
    assert row == ("| lever | 1/2 / 0.85 / 1 / 5.0 % / 1 / 1/2 | 30.0 |  |  | 1/1 / 0.90 / 0 / 10.0 % / 0 / 1/1 | "
                   "1 / 1.00 % / 2 / 50.0 % / 15.00 m (2 runs) |")


def straight(end_x, steps=3):
    return [[end_x * (s + 1) / steps, 0.0] for s in range(steps)]


def test_ensemble_by_hand(tmp_path):
    # Two inputs, K = 2, one track. Endpoints (x): A = {0: 10 (p 0.6), 1: 20 (0.4)},
    # B = {0: 11 (0.5), 1: 40 (0.5)}; each input weighs 1/2, so the pool is
    # 10: 0.3, 20: 0.2, 11: 0.25, 40: 0.25. Radius 2 m: 10 is kept and takes 11 (0.55);
    # then 40 (0.25; ahead of 20 on the tie-free order 0.25 > 0.2). K reached: 20 is dropped.
    # Normalised: 0.55 / 0.8 and 0.25 / 0.8. `mean`: the first mode's endpoint is
    # (0.3 * 10 + 0.25 * 11) / 0.55.
    a = {"s": {"t": {"probabilities": [0.6, 0.4], "trajectories": [straight(10), straight(20)]}}}
    b = {"s": {"t": {"probabilities": [1.0, 1.0], "trajectories": [straight(11), straight(40)]}}}
    paths = []
    for name, d in (("a", a), ("b", b)):
        paths.append(str(tmp_path / f"{name}.json"))
        with open(paths[-1], "w") as f:
            json.dump(d, f)
    tool = os.path.join(ROOT, "tools", "ensemble_nms.py")
    for how, first_end in (("pick", 10.0), ("mean", (0.3 * 10 + 0.25 * 11) / 0.55)):
        out = str(tmp_path / f"{how}.json")
        subprocess.run([sys.executable, tool, out, "2", how] + paths, check=True)
        t = json.load(open(out))["s"]["t"]
        assert [round(p, 9) for p in t["probabilities"]] == [round(0.55 / 0.8, 9), round(0.25 / 0.8, 9)]
        assert abs(t["trajectories"][0][-1][0] - round(first_end, 3)) < 1e-9
        assert t["trajectories"][1][-1][0] == 40.0


def write_timing(folder, scene, variant, rows):
    d = os.path.join(folder, scene, variant)
    os.makedirs(d)
    with open(os.path.join(d, "timing.csv"), "w") as f:
        f.write("step,cycle_ms,predict_ms,plan_ms,qp_ms,setup_ms,check_ms,sqp_iterations,qp_iterations,qp_rows\n")
        for r in rows:
            f.write(",".join(str(x) for x in r) + "\n")


def test_slow_cycles_by_hand(tmp_path):
    # Three cycles over two runs; two over 25 ms: (40 = 8 + 30 (QP 20, setup 2, checks 1,
    # rest 7) + 2) and (30 = 6 + 22 (QP 12, setup 2, checks 1, rest 7) + 2); mean 35 = 7 +
    # 26 (16, 2, 1, 7) + 2.
    write_timing(str(tmp_path), "sceneAAAAA", "cogdrive+tree", [
        [40, 40.0, 8.0, 30.0, 20.0, 2.0, 1.0, 15, 200, 2400],
        [41, 10.0, 7.0, 2.5, 1.0, 1.0, 0.2, 1, 8, 300]])
    write_timing(str(tmp_path), "sceneBBBBB", "cogdrive+tree", [[50, 30.0, 6.0, 22.0, 12.0, 2.0, 1.0, 9, 120, 900]])
    out = subprocess.run([sys.executable, os.path.join(ROOT, "tools", "slow_cycles.py"), str(tmp_path), "--top", "2"],
                         check=True, capture_output=True, text=True).stdout.strip().splitlines()
    assert out[2] == "| sceneAAA | cogdrive+tree | 40 | 40.0 | 8.0 | 30.0 | 20.0 | 2.0 | 1.0 | 7.0 | 200 | 2400 |"
    assert out[3] == "| sceneBBB | cogdrive+tree | 50 | 30.0 | 6.0 | 22.0 | 12.0 | 2.0 | 1.0 | 7.0 | 120 | 900 |"
    assert len(out) == 6  # two rows, a blank line, the summary
    assert out[5] == ("2 of 3 cycles over 25 ms; their mean (ms): cycle 35.0 = forecast 7.0 + plan 26.0 "
                      "(QP 16.0, setup 2.0, checks 1.0, rest 7.0) + 2.0 other")


def test_sharpness_bound_by_hand(tmp_path):
    # Two modes on a standard Gaussian future: k-medians puts them at the medians of the two
    # halves, +-z with z = inv_cdf(0.75); each holds half the mass (p(best) 0.5, brier - minFDE
    # 0.5 * 0.25 * 2 = 0.25), and E|x - z| over x > 0 is 2 phi(z) - phi(0) per half.
    from statistics import NormalDist
    import math
    z = NormalDist().inv_cdf(0.75)
    phi = lambda x: math.exp(-0.5 * x * x) / math.sqrt(2 * math.pi)
    out = subprocess.run([sys.executable, os.path.join(ROOT, "tools", "sharpness_bound.py"), "--modes", "2",
                          "--threshold", "0.4", "--spacings", "4"],
                         check=True, capture_output=True, text=True).stdout.strip().splitlines()
    fde = 2 * (2 * phi(z) - phi(0))
    near = NormalDist().cdf(z + 0.4) - NormalDist().cdf(z - 0.4)  # within 0.4 of +z (inside x > 0)
    assert out[2] == f"| k-medians | {fde:.3f} | {1 - 2 * near:.3f} | 0.500 | 0.250 |"
    # Modes at -2 and +2 (spacing 4): the same masses; E|x - 2| over x > 0 by the midpoint
    # rule, independent of the tool's closed form.
    cdf = NormalDist().cdf
    h = 1e-4
    half = sum(abs((i + 0.5) * h - 2) * phi((i + 0.5) * h) for i in range(100000)) * h
    mr = 1 - 2 * (cdf(2.4) - cdf(1.6))
    assert out[3] == f"| grid 4 | {2 * half:.3f} | {mr:.3f} | 0.500 | 0.250 |"


if __name__ == "__main__":  # without pytest (CMake falls back to a plain python3)
    import pathlib
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        test_rows_by_hand(pathlib.Path(d))
    with tempfile.TemporaryDirectory() as d:
        test_ensemble_by_hand(pathlib.Path(d))
    with tempfile.TemporaryDirectory() as d:
        test_slow_cycles_by_hand(pathlib.Path(d))
    with tempfile.TemporaryDirectory() as d:
        test_sharpness_bound_by_hand(pathlib.Path(d))
    print("ok")
