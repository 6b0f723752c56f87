"""`python3 -m pip install .` into a virtual environment, offline (--no-index: nothing may be
downloaded), then the installed package predicts a real scene with the shipped model."""
import os
import subprocess
import sys

from conftest import ROOT, av2_scenes, needs_model


@needs_model
def test_pip_install_offline_into_a_venv(tmp_path):
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], check=True)
    python = str(venv / "bin" / "python")
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)  # the installed package, not the build tree's
    build = os.environ.get("COGDRIVE_BUILD_DIR")
    if build:
        env["COGDRIVE_BUILD_DIR"] = build  # reuse the configured build: only the Python targets
    p = subprocess.run([python, "-m", "pip", "install", "--no-index", str(ROOT)], env=env, cwd=tmp_path,
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stdout + p.stderr
    script = ("import cogdrive, sys; s = cogdrive.load_scenario(sys.argv[1]); "
              "f = cogdrive.Predictor('cogdrive').predict(s); print(cogdrive.__file__, f.trajectories.shape)")
    p = subprocess.run([python, "-c", script, str(av2_scenes()[0])], env=env, cwd=tmp_path,
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert str(venv) in p.stdout and "6, 60, 2)" in p.stdout, p.stdout
