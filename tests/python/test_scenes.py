"""Scenes and maps from Python equal what `cogdrive inspect --json` reports."""
import json
import shutil

import numpy as np
import pytest

import cogdrive
from conftest import av2_scenes, cli_json, run_cli


@pytest.mark.parametrize("folder", av2_scenes(), ids=lambda p: p.name[:8])
def test_av2_scene_matches_inspect(folder):
    scene = cogdrive.load_scenario(folder)
    ref = cli_json("inspect", "--json", folder)
    assert scene.id == ref["scenario_id"] and scene.source == ref["source"] and scene.city == ref["city"]
    assert scene.focal_track_id == ref["focal_track_id"] and scene.ego_track_id == ref["ego_track_id"]
    assert (scene.num_timesteps, scene.num_observed, scene.dt_s) == (ref["num_timesteps"], ref["num_observed"], ref["dt_s"])
    A, T = ref["num_tracks"], ref["num_timesteps"]
    assert len(scene.track_ids) == A and len(set(scene.track_ids)) == A
    assert scene.positions.shape == (A, T, 2) and scene.velocities.shape == (A, T, 2)
    assert scene.headings.shape == (A, T) and scene.valid.shape == (A, T) and scene.sizes.shape == (A, 2)
    assert scene.timestamps_ns.shape == (T,) and np.all(np.diff(scene.timestamps_ns) > 0)
    # NaN exactly where a state is invalid.
    assert np.array_equal(np.isfinite(scene.positions[..., 0]), scene.valid)
    counts = lambda names: {n: names.count(n) for n in set(names)}
    assert counts(scene.object_types) == ref["object_types"]
    assert counts(scene.categories) == ref["categories"]
    assert scene.categories[scene.index_of(scene.focal_track_id)] == "focal"
    m = scene.map
    assert len(m.lane_ids) == ref["num_lane_segments"] and len(m.crossing_ids) == ref["num_crossings"]
    assert len(m.drivable_areas) == ref["num_drivable_areas"]
    assert len(m.centerlines) == len(m.lane_ids) == len(m.successors)
    assert all(c.ndim == 2 and c.shape[1] == 2 and len(c) >= 2 for c in m.centerlines)
    assert m.crossings.shape == (ref["num_crossings"], 2, 2, 2)
    assert m.speed_limits.shape == (len(m.lane_ids),) and np.all(np.isnan(m.speed_limits))  # AV2: none


def test_iter_scenarios_matches_inspect(av2_dir, interaction_dir):
    lines = [json.loads(l) for l in run_cli("inspect", "--json", av2_dir).splitlines() if l.strip()]
    assert [s.id for s in cogdrive.iter_scenarios(av2_dir)] == [r["scenario_id"] for r in lines]
    lines = [json.loads(l) for l in run_cli("inspect", "--json", interaction_dir).splitlines() if l.strip()]
    scenes = list(cogdrive.iter_scenarios(interaction_dir))
    assert len(scenes) == len(lines) > 1
    for s, r in zip(scenes, lines):
        assert (s.id, len(s.track_ids), s.num_timesteps) == (r["scenario_id"], r["num_tracks"], r["num_timesteps"])
    one = cogdrive.load_scenario(lines[0]["path"], index=1)
    assert one.id == lines[1]["scenario_id"]


def test_bad_paths_and_files_raise_with_the_file_named(tmp_path, av2_dir):
    with pytest.raises(cogdrive.InputError, match="no/such/folder"):
        cogdrive.load_scenario(tmp_path / "no/such/folder")
    src = next(av2_dir.iterdir())
    bad = tmp_path / src.name
    shutil.copytree(src, bad)
    parquet = next(bad.glob("scenario_*.parquet"))
    parquet.write_bytes(parquet.read_bytes()[: 3000])
    with pytest.raises(cogdrive.InputError, match=parquet.name):
        cogdrive.load_scenario(bad)
    with pytest.raises(cogdrive.InputError, match=parquet.name):
        list(cogdrive.iter_scenarios(tmp_path))
    with pytest.warns(RuntimeWarning, match=parquet.name):
        assert list(cogdrive.iter_scenarios(tmp_path, skip_bad=True)) == []
    with pytest.raises(cogdrive.InputError, match="index"):
        cogdrive.load_scenario(src, index=3)
    with pytest.raises(cogdrive.InputError, match="no track"):
        cogdrive.load_scenario(src).index_of("nobody")
