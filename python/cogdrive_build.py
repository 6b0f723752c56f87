"""In-tree PEP 517 build backend of the `cogdrive` Python package (pyproject.toml).

`python3 -m pip install .` works offline: the backend needs nothing from PyPI (no build
requirements), builds the extension with the project's CMake (the Debian packages of the
Makefile: LibTorch, Eigen, Ipopt, pybind11, ...) and packs a wheel of
cogdrive/{__init__.py, _cogdrive*.so, models/*.pt}. The wheel links the system's shared
libraries (libtorch, libipopt, ...): it is for this machine's Debian, not for PyPI.

Build folder: $COGDRIVE_BUILD_DIR when set (e.g. the `build/` that `make` made: only the
Python targets are built there), else build-python/ in the source tree (configured once,
then incremental).
"""
import base64
import hashlib
import os
import pathlib
import subprocess
import sys
import sysconfig
import zipfile

NAME = "cogdrive"
VERSION = "0.1.0"
ROOT = pathlib.Path(__file__).resolve().parent.parent


def _build_extension():
    build = pathlib.Path(os.environ.get("COGDRIVE_BUILD_DIR") or ROOT / "build-python")
    if not (build / "CMakeCache.txt").exists():
        subprocess.check_call([
            "cmake", "-S", str(ROOT), "-B", str(build), "-DCMAKE_BUILD_TYPE=Release",
            "-DCOGDRIVE_BUILD_TESTS=OFF", "-DCOGDRIVE_BUILD_BENCH=OFF",
            f"-DPython3_EXECUTABLE={sys.executable}"])
    subprocess.check_call(["cmake", "--build", str(build), "--target", "cogdrive_python",
                           "-j", str(os.cpu_count() or 2)])
    package = build / "python" / NAME
    if not list(package.glob("_cogdrive*.so")):
        raise RuntimeError(f"{package}: the extension was not built (is pybind11-dev installed?)")
    return package


def _metadata():
    return (f"Metadata-Version: 2.1\nName: {NAME}\nVersion: {VERSION}\n"
            "Summary: CogDrive: prediction-planning fusion for autonomous driving (C++ core)\n"
            "Requires-Python: >=3.9\nRequires-Dist: numpy\n")


def _tag():
    py = f"cp{sys.version_info.major}{sys.version_info.minor}"
    return f"{py}-{py}-{sysconfig.get_platform().replace('-', '_').replace('.', '_')}"


def get_requires_for_build_wheel(config_settings=None):
    return []


def prepare_metadata_for_build_wheel(metadata_directory, config_settings=None):
    info = pathlib.Path(metadata_directory) / f"{NAME}-{VERSION}.dist-info"
    info.mkdir(parents=True, exist_ok=True)
    (info / "METADATA").write_text(_metadata())
    return info.name


def build_wheel(wheel_directory, config_settings=None, metadata_directory=None):
    package = _build_extension()
    files = {f"{NAME}/{p.name}": p for p in sorted(package.iterdir()) if p.suffix in (".py", ".so")}
    for p in sorted((ROOT / "models").glob("*")):
        if p.suffix in (".pt", ".json", ".md"):
            files[f"{NAME}/models/{p.name}"] = p
    info = f"{NAME}-{VERSION}.dist-info"
    generated = {
        f"{info}/METADATA": _metadata().encode(),
        f"{info}/WHEEL": (f"Wheel-Version: 1.0\nGenerator: cogdrive_build\nRoot-Is-Purelib: false\n"
                          f"Tag: {_tag()}\n").encode(),
    }
    name = f"{NAME}-{VERSION}-{_tag()}.whl"
    target = pathlib.Path(wheel_directory) / name
    tmp = target.with_suffix(".tmp")
    record = []
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as whl:
        items = [(arc, path.read_bytes()) for arc, path in files.items()] + list(generated.items())
        for arc, data in items:
            whl.writestr(arc, data)
            digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
            record.append(f"{arc},sha256={digest},{len(data)}")
        record.append(f"{info}/RECORD,,")
        whl.writestr(f"{info}/RECORD", "\n".join(record) + "\n")
    os.replace(tmp, target)
    return name
