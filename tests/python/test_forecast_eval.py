"""Predictors and metrics from Python: shapes, and the same numbers as `cogdrive eval --json`."""
import threading
import time

import numpy as np
import pytest

import cogdrive
from conftest import ROOT, av2_scenes, cli_json, needs_model, run_cli


def without_time(report):
    report.pop("seconds", None)
    return report


@pytest.mark.parametrize("spec,k", [("constant-velocity", 1), ("lane-following", 6), pytest.param("cogdrive", 6, marks=needs_model)])
def test_predict_shapes_and_probabilities(spec, k):
    scene = cogdrive.load_scenario(av2_scenes()[0])
    forecast = cogdrive.Predictor(spec).predict(scene)
    A = len(forecast.track_ids)
    assert A == int(scene.valid[:, scene.num_observed - 1].sum())
    T = scene.num_timesteps - scene.num_observed
    assert forecast.trajectories.shape == (A, k, T, 2) and forecast.headings.shape == (A, k, T)
    assert forecast.covariances.shape == (A, k, T, 2, 2)
    assert forecast.probabilities.shape == (k,) and abs(forecast.probabilities.sum() - 1) < 1e-6
    own = forecast.agent_probabilities
    assert own.shape == (A, k) and np.allclose(own.sum(axis=1), 1.0, atol=1e-6)
    assert np.all(np.isfinite(forecast.trajectories)) and forecast.origin_step == scene.num_observed - 1
    # The first predicted step is near where each agent is now (< 4 m at 0.1 s).
    rows = [scene.index_of(t) for t in forecast.track_ids]
    now = scene.positions[rows, scene.num_observed - 1]
    assert np.all(np.linalg.norm(forecast.trajectories[:, :, 0] - now[:, None], axis=-1) < 4.0)
    if spec == "cogdrive":
        # Conditioned on the planning ego: another ego gives other forecasts of the neighbours.
        other = scene.track_ids[rows[1]] if forecast.track_ids[0] == "AV" else "AV"
        f2 = cogdrive.Predictor(spec).predict(scene, ego=other)
        assert sorted(f2.track_ids) == sorted(forecast.track_ids)
        order = [f2.track_ids.index(t) for t in forecast.track_ids]
        assert np.abs(f2.trajectories[order] - forecast.trajectories).max() > 1e-3


@needs_model
def test_route_completion_replaces_only_less_probable_modes():
    # docs/MODEL.md section 11: at most route_modes modes per agent change, never the most
    # probable one, and the probabilities stay; the default is the model itself.
    scene = cogdrive.load_scenario(av2_scenes()[1])
    plain = cogdrive.Predictor("cogdrive").predict(scene)
    done = cogdrive.Predictor("cogdrive", route_modes=1).predict(scene)
    assert done.track_ids == plain.track_ids
    assert np.array_equal(done.agent_probabilities, plain.agent_probabilities)
    changed = np.abs(done.trajectories - plain.trajectories).max(axis=(2, 3)) > 0  # [A, K]
    assert changed.sum(axis=1).max() <= 1 and changed.any()
    best = plain.agent_probabilities.argmax(axis=1)
    assert not changed[np.arange(len(best)), best].any()
    with pytest.raises(cogdrive.ConfigError, match="route-modes"):
        cogdrive.Predictor("cogdrive", route_modes=-1)


def test_evaluate_predictor_equals_cli(av2_dir):
    for targets in ("focal", "scored"):
        ref = cli_json("eval", "--predictor", "lane-following", "--targets", targets, "--json", "--data", av2_dir)
        got = cogdrive.evaluate(cogdrive.Predictor("lane-following"), av2_dir, targets=targets)
        assert without_time(got) == without_time(ref)


def test_evaluate_file_equals_cli(av2_dir, tmp_path):
    saved = tmp_path / "p.json"
    run_cli("eval", "--predictor", "lane-following", "--save-predictions", saved, "--data", av2_dir)
    ref = cli_json("eval", "--predictions", saved, "--json", "--data", av2_dir)
    assert without_time(cogdrive.evaluate(saved, av2_dir)) == without_time(ref)
    assert without_time(cogdrive.evaluate(str(saved), str(av2_dir))) == without_time(ref)


def test_submission_round_trip_equals_cli(av2_dir, tmp_path):
    scenes = list(cogdrive.iter_scenarios(av2_dir))
    lf = cogdrive.Predictor("lane-following")
    forecasts = {s.id: lf.predict(s) for s in scenes}
    parquet = tmp_path / "submission.parquet"
    summary = cogdrive.write_submission(forecasts, parquet)
    assert summary["num_scenarios"] == 4 and summary["num_rows"] == 6 * summary["num_tracks"]
    assert parquet.read_bytes()[:4] == b"PAR1" and parquet.read_bytes()[-4:] == b"PAR1"
    ref = cli_json("eval", "--predictions", parquet, "--json", "--data", av2_dir)
    got = cogdrive.evaluate(parquet, av2_dir)
    assert without_time(got) == without_time(ref)
    in_memory = cogdrive.evaluate(forecasts, scenes)
    for key in ("minADE_6", "minFDE_6", "MR_6", "brier_minFDE_6", "minJointFDE_6"):
        assert got.get(key) == in_memory.get(key), key
    saved = tmp_path / "p.json"  # a JSON predictions file converts too
    run_cli("eval", "--predictor", "lane-following", "--save-predictions", saved, "--data", av2_dir)
    assert cogdrive.write_submission(saved, tmp_path / "from_json.parquet", codec="none")["num_scenarios"] == 4
    with pytest.raises(cogdrive.ConfigError, match="codec"):
        cogdrive.write_submission(forecasts, tmp_path / "x.parquet", codec="lz4")


def test_evaluate_in_memory_forecasts(av2_dir):
    scenes = list(cogdrive.iter_scenarios(av2_dir))
    lf = cogdrive.Predictor("lane-following")
    forecasts = {s.id: lf.predict(s) for s in scenes}
    got = cogdrive.evaluate(forecasts, scenes)
    ref = cogdrive.evaluate(lf, av2_dir)
    for key in ("minADE_6", "minFDE_6", "MR_6", "brier_minFDE_6", "minFDE_1", "num_scenes"):
        assert got[key] == ref[key], key
    one = cogdrive.evaluate(forecasts[scenes[0].id], scenes[0])
    assert one["num_scenes"] == 1


def test_evaluate_rejects_bad_arguments(av2_dir):
    with pytest.raises(cogdrive.ConfigError, match="targets"):
        cogdrive.evaluate(cogdrive.Predictor("lane-following"), av2_dir, targets="everyone")
    with pytest.raises(cogdrive.ConfigError, match="predictor"):
        cogdrive.Predictor("no-such-predictor")
    with pytest.raises(cogdrive.InputError, match="missing.json"):
        cogdrive.evaluate(ROOT / "missing.json", av2_dir)
    with pytest.raises(cogdrive.ConfigError, match="Forecast"):
        cogdrive.evaluate({"x": 1}, av2_dir)


def longest_pause_beside(call):
    """(the call's duration, the longest pause of a Python loop running beside it)."""
    span, done = [0.0], threading.Event()

    def work():
        start = time.perf_counter()
        call()
        span[0] = time.perf_counter() - start
        done.set()

    t = threading.Thread(target=work)
    last, longest = time.perf_counter(), 0.0  # before start(): the worker may run at once
    t.start()
    while not done.is_set():
        now = time.perf_counter()
        longest, last = max(longest, now - last), now
    longest = max(longest, time.perf_counter() - last)
    t.join()
    return span[0], longest


def test_long_calls_release_the_gil(av2_dir):
    # The control: a call that holds the GIL pauses the loop for (nearly) its whole length.
    span, longest = longest_pause_beside(lambda: cogdrive._cogdrive._hold_gil(0.3))
    assert longest > 0.5 * span, ("the measurement does not see a held GIL", span, longest)
    scene = cogdrive.load_scenario(av2_scenes()[0])
    predictor = cogdrive.Predictor("cogdrive" if cogdrive.HAS_MODEL else "lane-following", threads=1)
    def predict_passes():
        for _ in range(3):
            for s in cogdrive.iter_scenarios(av2_dir):
                predictor.predict(s)

    for name, unit in (("simulate", lambda: cogdrive.simulate(scene, predictor=predictor, duration_s=6.0)),
                       ("evaluate", lambda: cogdrive.evaluate(predictor, av2_dir)),
                       ("predict", predict_passes)):
        # The unit again and again for 0.3 s, each timed: a held GIL pauses the loop beside it
        # for a whole unit. One unit can be as short as 0.04 s on a quiet machine, so the
        # floor is on the unit (20 ms: the interpreter's 5 ms switch interval stays well under
        # half of it), not on the whole span (a span floor of 0.05 s failed at 0.043 s).
        units = []

        def repeated():
            start = time.perf_counter()
            while not units or time.perf_counter() - start < 0.3:
                t0 = time.perf_counter()
                unit()
                units.append(time.perf_counter() - t0)

        span, longest = longest_pause_beside(repeated)
        shortest = min(units)
        # Released, the pauses are the interpreter's switch interval, not a unit.
        assert shortest > 0.02 and longest < 0.5 * shortest, (name, shortest, longest)
