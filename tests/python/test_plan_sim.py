"""Planning, closed-loop simulation and pictures from Python: the same plans and metrics as
`cogdrive plan --json` and `cogdrive sim`."""
import json
import subprocess
import sys

import numpy as np
import pytest

import cogdrive
from conftest import ROOT, av2_scenes, cli_json, needs_model, run_cli

WALL_TIME_FIELDS = {"plan_ms", "predict_ms", "cycle_ms", "plan_times_ms", "cycle_times_ms"}


def deterministic_options():
    """What `cogdrive plan` uses: a work budget, no wall clock."""
    o = cogdrive.PlannerOptions()
    o.max_sqp_iterations, o.time_budget_s, o.work_budget_qp_iterations = 20, 0.0, 2000
    return o


@pytest.mark.parametrize("folder", av2_scenes()[:2], ids=lambda p: p.name[:8])
def test_plan_equals_cli(folder):
    scene = cogdrive.load_scenario(folder)
    ref = cli_json("plan", folder, "--t", 49, "--predictor", "lane-following", "--json")
    plan = cogdrive.Planner(deterministic_options()).plan(scene, t=49, predictor=cogdrive.Predictor("lane-following"))
    assert (plan.status, plan.fallback, plan.verified_safe) == (ref["status"], ref["fallback"], ref["verified_safe"])
    assert (plan.sqp_iterations, plan.qp_iterations, plan.qp_rows, len(plan.branches)) == (
        ref["sqp_iterations"], ref["qp_iterations"], ref["qp_rows"], ref["branches"])
    assert plan.planned_stop == ref["planned_stop"]
    assert (plan.limiter != "") == ("limiter" in ref)  # what holds the plan, as `plan --json` names it
    if "limiter" in ref:
        assert plan.limiter.startswith(ref["limiter"]["kind"])
    assert len(plan.agent_ids) == ref["num_agents"] and plan.ego_id == ref["ego"]
    ex = plan.execute
    assert ex.shape[1] == len(cogdrive.TRAJECTORY_COLUMNS) == 9 and np.all(np.isfinite(ex))
    ego_now = scene.positions[scene.index_of("AV"), 49]
    assert np.linalg.norm(ex[0, 1:3] - ego_now) < 0.5 and ex[0, 0] == 0.0
    if not plan.used_fallback:
        assert abs(sum(b["probability"] for b in plan.branches) - 1) < 1e-6
        root_end = plan.root[-1, 0]
        assert all(b["states"][0, 0] > root_end for b in plan.branches)


def test_plan_keeps_parked_cars_parked_as_the_cli():
    folders = [f for f in av2_scenes() if f.name.startswith("f4eaa49a")]
    if not folders:
        pytest.skip("no f4eaa49a")
    scene = cogdrive.load_scenario(folders[0])
    for flags, keep in (((), True), (("--no-keep-parked",), False)):
        ref = cli_json("plan", folders[0], "--t", 70, "--predictor", "lane-following", "--json", *flags)
        plan = cogdrive.Planner(deterministic_options()).plan(
            scene, t=70, predictor=cogdrive.Predictor("lane-following"), keep_parked=keep)
        assert (plan.status, plan.sqp_iterations, plan.qp_iterations, plan.qp_rows) == (
            ref["status"], ref["sqp_iterations"], ref["qp_iterations"], ref["qp_rows"]), flags


@needs_model
def test_plan_from_a_model_forecast_and_warm_start():
    scene = cogdrive.load_scenario(av2_scenes()[0])
    forecast = cogdrive.Predictor("cogdrive").predict(scene, t=45, ego="AV", horizon=50)
    planner = cogdrive.Planner(deterministic_options())
    first = planner.plan(scene, t=45, forecast=forecast)
    assert first.status in {"converged", "iteration_limit", "stalled", "fallback_infeasible", "fallback_time_budget"}
    assert not first.warm_started
    second = planner.plan(scene, t=46, predictor=cogdrive.Predictor("cogdrive"))
    assert second.warm_started
    with pytest.raises(cogdrive.ConfigError, match="step 45"):
        planner.plan(scene, t=47, forecast=forecast)
    with pytest.raises(cogdrive.Error, match="nobody"):
        cogdrive.Planner().plan(scene, ego="nobody")


def test_simulate_equals_cli(tmp_path):
    folder = av2_scenes()[2]
    out = tmp_path / "sim"
    run_cli("sim", folder, "--predictor", "lane-following", "--planner", "tree", "--duration", 2,
            "--target-speed", 8, "--pictures", 0, "--out", out, "--no-progress")
    scene = cogdrive.load_scenario(folder)
    ref = json.loads(next(out.glob("*/lane-following+tree/metrics.json")).read_text())
    got = cogdrive.simulate(scene, predictor="lane-following", duration_s=2.0, target_speed=8.0,
                            pictures=str(tmp_path / "pics"))
    for key in WALL_TIME_FIELDS:
        ref.pop(key, None), got.pop(key, None)
    assert got == ref
    # The logged ego's comfort over the same 2 s is judged (the log holds the AV past them).
    assert got["logged_comfort"]["comfortable"] in (True, False), got["logged_comfort"]
    assert (tmp_path / "pics" / "snapshots.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "pics" / "run.gif").read_bytes()[:6] == b"GIF89a"
    # The step-by-step trace is the CLI's, byte for byte (no wall times in it).
    cli_trace = next(out.glob("*/lane-following+tree/trace.csv")).read_text()
    assert (tmp_path / "pics" / "trace.csv").read_text() == cli_trace
    assert len(cli_trace.splitlines()) == 1 + 21  # header, 2 s of 0.1 s steps and the start
    # tools/plot_trace.py draws it, and names a file that is not a trace.
    plot = [sys.executable, str(ROOT / "tools" / "plot_trace.py")]
    subprocess.run(plot + [str(tmp_path / "trace.png"), f"run={tmp_path / 'pics' / 'trace.csv'}"], check=True)
    assert (tmp_path / "trace.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    bad = subprocess.run(plot + [str(tmp_path / "bad.png"), f"x={out / 'summary.json'}"], capture_output=True, text=True)
    assert bad.returncode != 0 and "summary.json: not a cogdrive trace.csv" in bad.stderr
    assert not (tmp_path / "bad.png").exists()
    with pytest.raises(cogdrive.ConfigError, match="agents"):
        cogdrive.simulate(scene, agents="telepathic")


def test_simulate_config_equals_cli_config(tmp_path):
    # A config dict is what a `cogdrive sim --config` file holds: the same run either way.
    folder = av2_scenes()[2]
    config = {"planner": {"weights": {"speed": 2.0}, "clearance_m": 0.4}, "idm": {"max_accel_mps2": 1.2},
              "duration_s": 2.0}
    (tmp_path / "config.json").write_text(json.dumps(config))
    out = tmp_path / "sim"
    run_cli("sim", folder, "--predictor", "lane-following", "--planner", "tree", "--target-speed", 8,
            "--config", tmp_path / "config.json", "--agents", "idm", "--pictures", 0, "--out", out, "--no-progress")
    ref = json.loads(next(out.glob("*/lane-following+tree+idm/metrics.json")).read_text())
    scene = cogdrive.load_scenario(folder)
    got = cogdrive.simulate(scene, predictor="lane-following", agents="idm", target_speed=8.0, config=config)
    plain = cogdrive.simulate(scene, predictor="lane-following", agents="idm", target_speed=8.0, duration_s=2.0)
    for key in WALL_TIME_FIELDS:
        for m in (ref, got, plain):
            m.pop(key, None)
    assert got == ref
    assert got["cycles"] == 20 and plain != got  # the config's duration, and its options changed the run
    with pytest.raises(cogdrive.ConfigError, match=r"simulate\(config=\.\.\.\).*planner.weights.sped"):
        cogdrive.simulate(scene, config={"planner": {"weights": {"sped": 2.0}}})
    with pytest.raises(cogdrive.ConfigError, match="not both"):
        cogdrive.simulate(scene, config={"planner": {}}, planner_options=deterministic_options())


def test_render(tmp_path):
    scene = cogdrive.load_scenario(av2_scenes()[0])
    png = b"\x89PNG\r\n\x1a\n"
    cogdrive.render(scene, str(tmp_path / "scene.png"), future=True)
    forecast = cogdrive.Predictor("lane-following").predict(scene)
    cogdrive.render(scene, str(tmp_path / "forecast.png"), forecast=forecast)
    plan = cogdrive.Planner(deterministic_options()).plan(scene)
    cogdrive.render(scene, str(tmp_path / "plan.png"), plan=plan)
    sizes = {p: (tmp_path / p).stat().st_size for p in ("scene.png", "forecast.png", "plan.png")}
    assert all((tmp_path / p).read_bytes()[:8] == png for p in sizes)
    assert len(set(sizes.values())) == 3  # three different pictures
    with pytest.raises(cogdrive.Error, match="step"):
        cogdrive.render(scene, str(tmp_path / "x.png"), t=10_000)


def test_every_planner_option_reaches_python():
    """The options' one field list (the config files') is what Python sees: every top-level
    option a property, nested ones through set()/fields(), bad names and types refused."""
    o = cogdrive.PlannerOptions()
    fields = o.fields()
    assert "braking_onset_jerk" in fields and "weights.jerk" in fields and "limits.max_lateral_acceleration" in fields
    for name, value in fields.items():
        if "." not in name:
            assert getattr(o, name) == value
    o.speed_up_jerk = 3.0
    o.set("weights.jerk", 8.0)
    o.limits.max_lateral_acceleration = 6.0
    after = o.fields()
    assert (after["speed_up_jerk"], after["weights.jerk"], after["limits.max_lateral_acceleration"]) == (3.0, 8.0, 6.0)
    with pytest.raises(cogdrive.ConfigError, match="no such option"):
        o.set("weights.nope", 1.0)
    with pytest.raises(cogdrive.ConfigError, match="max_branches"):
        o.set("max_branches", "three")
