#!/usr/bin/env python3
"""Every shell command in README.md's ```sh blocks runs and exits 0.

The commands run as a fresh clone would run them: from a scratch checkout folder whose
build/bin/cogdrive is the binary under test and whose models/, configs/ and tools/ are the
source tree's, beside a shared/data that is the real data folder, so "../shared/data"
resolves as written. Outputs go into the scratch folder (deleted afterwards unless --keep).
Each block runs as one bash script (set -e, commands traced), so a command that starts
something in the background (`&`) and a later `wait` work as in a terminal.

A few commands are changed or skipped, each for the reason in ADAPTED; everything else runs
exactly as written. An ADAPTED entry whose command is no longer in the README fails the
test, so the list cannot go stale.

  readme_commands.py --cli BUILD/bin/cogdrive [--source ROOT] [--data DIR] [--keep]

Exit 0 all ran, 1 a command failed (its output is printed), 77 skipped: the binary has no
model support (a build without LibTorch cannot run `predict`, `train`, `--model`).
Needs only python3's standard library and bash.
"""
import argparse
import os
import pathlib
import re
import shutil
import subprocess
import sys
import tempfile
import time

SKIP = 77

# README command (the whole line, continuation lines joined) -> (what runs instead, or None
# to skip it; why).
ADAPTED = {
    "make demo   # installs missing Debian packages, builds, runs the demo (pictures in out/demo/)": (
        "build/bin/cogdrive demo --out out/demo --scenes 2",
        "`make demo` is `make build` (this build) + `cogdrive demo --out out/demo`; 2 generated "
        "scenes instead of 8 keep it near a minute",
    ),
    "make test   # installs missing Debian packages, builds, runs every test": (
        None,
        "`make test` runs ctest, which runs this test: it would recurse",
    ),
    "AGENTS=idm tools/real_scene_table.sh out/real_table   # every AV2 scene from 3.0, 4.0, 5.0 s, as a Markdown table": (
        "AGENTS=idm tools/real_scene_table.sh out/real_table ../shared/data/av2 4.0",
        "one start time instead of three (the script's optional arguments): a third of the runs",
    ),
    "/usr/bin/python3 tools/other_egos.py out/other_egos   # other drivers' seats (20 runs), as a Markdown table": (
        "/usr/bin/python3 tools/other_egos.py out/other_egos --starts 4.0",
        "one start time instead of three: a third of the runs",
    ),
    "build/bin/cogdrive generate --out out/scenes --scenes 240 --seed 4242 --rare-share 0.2": (
        "build/bin/cogdrive generate --out out/scenes --scenes 8 --seed 4242 --rare-share 0.2",
        "8 scenes instead of 240 (SUMO: minutes on two cores)",
    ),
    "build/bin/cogdrive generate --out out/quick_train --scenes 1200 --seed 11 --timing interaction   # ~3 min": (
        "build/bin/cogdrive generate --out out/quick_train --scenes 16 --seed 11 --timing interaction",
        "16 scenes instead of 1200 (~3 min), enough for the training commands below",
    ),
}
# Training commands: the same, stopped after two steps (the config's 1200 take minutes).
TRAIN_UNTIL = " --until-step 2"
TRAIN_WHY = "stopped after 2 steps (--until-step): the config's 1200 take minutes"


def sh_blocks(readme):
    """The commands of each ```sh block: continuation lines joined, blank lines dropped."""
    blocks = []
    for body in re.findall(r"^```sh\n(.*?)^```", readme, re.S | re.M):
        commands, pending = [], ""
        for line in body.splitlines():
            if line.rstrip().endswith("\\"):
                pending += line.rstrip()[:-1].rstrip() + " "
                continue
            command = (pending + line.strip()).strip()
            pending = ""
            if command and not command.startswith("#"):
                commands.append(command)
        blocks.append(commands)
    return blocks


def adapt(command, used):
    """(what runs for a README command or None, why it differs); records the ADAPTED
    entries used."""
    key = re.sub(r"\s+", " ", command)
    for readme_command, (instead, why) in ADAPTED.items():
        if re.sub(r"\s+", " ", readme_command) == key:
            used.add(readme_command)
            return instead, why
    if re.search(r"\bcogdrive train\b", command):
        # the flag goes after the config and its flags: before a comment, a `&` or a `;`
        token = r"[^\s;&|]+"
        pattern = rf"(cogdrive train {token}(?: --[\w-]+ {token})*)"
        return re.sub(pattern, r"\1" + TRAIN_UNTIL, command, count=1), TRAIN_WHY
    return command, ""


def has_model(cli):
    help_text = subprocess.run([cli, "--help"], capture_output=True, text=True).stdout
    return re.search(r"^\s+train\s", help_text, re.M) is not None


def make_checkout(root, source, data, cli):
    repo = root / "cogdrive"
    (repo / "build" / "bin").mkdir(parents=True)
    os.symlink(cli, repo / "build" / "bin" / "cogdrive")
    python = pathlib.Path(cli).parents[1] / "python"  # the build's Python package (tools/other_egos.py)
    if python.is_dir():
        os.symlink(python, repo / "build" / "python")
    for name in ("models", "configs", "tools"):
        os.symlink(source / name, repo / name)
    (root / "shared").mkdir()
    os.symlink(data, root / "shared" / "data")
    return repo


def main():
    here = pathlib.Path(__file__).resolve()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cli", required=True)
    parser.add_argument("--source", default=str(here.parents[1]))
    parser.add_argument("--data", default=os.environ.get("COGDRIVE_SHARED_DATA", str(here.parents[2] / "shared" / "data")))
    parser.add_argument("--keep", action="store_true", help="keep the scratch folder")
    args = parser.parse_args()
    cli = str(pathlib.Path(args.cli).resolve())
    source = pathlib.Path(args.source).resolve()
    data = pathlib.Path(args.data).resolve()
    if not has_model(cli):
        print("skipped: this cogdrive has no model support (a build without LibTorch)")
        return SKIP
    if not (data / "av2").is_dir():
        print(f"skipped: no shared data at {data}")
        return SKIP

    blocks = sh_blocks((source / "README.md").read_text())
    used = set()
    scripts = []
    for commands in blocks:
        lines = []
        for command in commands:
            instead, why = adapt(command, used)
            if instead is None:
                print(f"not run: {command}\n  why: {why}")
            else:
                if instead != command:
                    print(f"adapted: {command}\n  runs: {instead}\n  why: {why}")
                lines.append(instead)
        scripts.append(lines)
    stale = set(ADAPTED) - used
    if stale:
        print("ADAPTED names commands the README no longer has:\n  " + "\n  ".join(sorted(stale)))
        return 1
    if sum(len(s) for s in scripts) < 10:
        print(f"only {sum(len(s) for s in scripts)} commands found in README.md's sh blocks")
        return 1

    root = pathlib.Path(tempfile.mkdtemp(prefix="readme_commands_"))
    try:
        repo = make_checkout(root, source, data, cli)
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
        for i, lines in enumerate(scripts):
            if not lines:
                continue
            script = "set -euo pipefail\nset -x\n" + "\n".join(lines) + "\n"
            start = time.monotonic()
            p = subprocess.run(["bash", "-c", script], cwd=repo, env=env, capture_output=True, text=True)
            seconds = time.monotonic() - start
            status = "ok" if p.returncode == 0 else f"FAILED (exit {p.returncode})"
            print(f"block {i + 1}: {len(lines)} commands, {seconds:.0f} s: {status}")
            if p.returncode != 0:
                print(p.stdout[-6000:])
                print(p.stderr[-6000:])
                return 1
        return 0
    finally:
        if args.keep:
            print(f"kept {root}")
        else:
            shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
