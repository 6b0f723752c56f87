"""CogDrive from Python: scenes, forecasts, metrics, the trajectory-tree planner and closed-loop
simulation, over the same C++ core as the `cogdrive` command.

Conventions: numpy float64 arrays (int64 ids and timestamps, bool masks) in the scenario's map
frame (Argoverse 2: city frame), metres, radians (CCW from +x), seconds, m/s. Per-step scene
arrays are NaN where a track is not valid (``Scenario.valid``). Long calls release the GIL.
Errors are ``cogdrive.Error`` (``InputError`` for bad files, naming the file and field;
``ConfigError`` for bad arguments), carrying the C++ message.

Example::

    import cogdrive
    scene = cogdrive.load_scenario("../shared/data/av2/0a1b...")      # an AV2 scenario folder
    forecast = cogdrive.Predictor("lane-following").predict(scene)    # K=6 modes of every agent
    print(forecast.trajectories.shape)                                # (A, K, T, 2)
    print(cogdrive.evaluate({scene.id: forecast}, scene)["minFDE_6"])
"""
from ._cogdrive import (  # noqa: F401  (the public API)
    HAS_MODEL,
    TRAJECTORY_COLUMNS,
    ConfigError,
    Error,
    Forecast,
    InputError,
    Map,
    Planner,
    PlannerOptions,
    PlanResult,
    Predictor,
    Scenario,
    VehicleLimits,
    evaluate,
    load_scenario,
    predictor_names,
    render,
    simulate,
    write_submission,
)
from . import _cogdrive

__version__ = "0.1.0"


def iter_scenarios(path, skip_bad=False):
    """Yields every scene under ``path`` (a scenario file, an AV2 scenario folder, a folder of
    thousands, an INTERACTION CSV with its cases, or a CogDrive shard), in the order
    ``cogdrive eval`` reads them. A source that cannot be read raises ``InputError``; with
    ``skip_bad=True`` it is skipped with a ``RuntimeWarning`` naming the file instead."""
    import warnings

    for source, kind in _cogdrive._list_sources(str(path)):
        try:
            scenes = _cogdrive._load_source(source, kind)
        except Error as e:
            if not skip_bad:
                raise
            warnings.warn(f"skipped {source}: {e}", RuntimeWarning, stacklevel=2)
            continue
        yield from scenes
