"""Fixtures of the Python package's tests: the real scenes (../shared/data, or
$COGDRIVE_SHARED_DATA), the `cogdrive` CLI ($COGDRIVE_CLI) to compare against, and a run
helper. ctest sets PYTHONPATH to the build tree's python/ folder."""
import json
import os
import pathlib
import subprocess

import pytest

try:  # absent for the tests that need no package (test_submission_decode.py)
    import cogdrive

    HAS_MODEL = cogdrive.HAS_MODEL
except ImportError:
    cogdrive, HAS_MODEL = None, False

ROOT = pathlib.Path(__file__).resolve().parents[2]
DATA = pathlib.Path(os.environ.get("COGDRIVE_SHARED_DATA", ROOT.parent / "shared" / "data"))
CLI = os.environ.get("COGDRIVE_CLI", str(ROOT / "build" / "bin" / "cogdrive"))


def av2_scenes():
    return sorted(p for p in (DATA / "av2").iterdir() if p.is_dir())


@pytest.fixture(scope="session")
def av2_dir():
    if not (DATA / "av2").is_dir():
        pytest.skip(f"no shared data at {DATA}")
    return DATA / "av2"


@pytest.fixture(scope="session")
def interaction_dir():
    return DATA / "interaction"


def run_cli(*args, check=True):
    """Runs the CLI; returns stdout. Raises with stderr on failure."""
    p = subprocess.run([CLI, *map(str, args)], capture_output=True, text=True)
    if check and p.returncode != 0:
        raise AssertionError(f"cogdrive {' '.join(map(str, args))} -> {p.returncode}\n{p.stderr}")
    return p.stdout


def cli_json(*args):
    return json.loads(run_cli(*args))


needs_model = pytest.mark.skipif(not HAS_MODEL, reason="a build without LibTorch: no learned model")
