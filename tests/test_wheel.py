"""The wheel, installed as a user installs it: built from the repository, its only top-level
package is ``quadsweep``; installed into a fresh virtualenv (its dependencies taken from
this one's site-packages, so that nothing is downloaded), ``sweep --help``, ``sweep pid``
and ``python -m quadsweep --help`` work, and ``import stl`` finds nothing of ours."""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_the_wheel_installs_quadsweep_alone_and_its_commands_run(tmp_path):
    built = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
         "-w", str(tmp_path), str(ROOT)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert built.returncode == 0, built.stderr
    (wheel,) = tmp_path.glob("quadsweep-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert tops == {"quadsweep"}, tops

    clean = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env = tmp_path / "venv"
    venv.create(env)  # no pip of its own: this one's installs into it (--python)
    py = env / "bin" / "python"
    site = subprocess.run(
        [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True, text=True, check=True, env=clean,
    ).stdout.strip()  # fmt: skip
    # This venv's dependencies, without its editable quadsweep (a .pth line adds a directory
    # to the path; the editable install's own .pth in it is not read).
    (Path(site) / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    installed = subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "--no-index", "-q",
         str(wheel)],
        capture_output=True, text=True, timeout=300, env=clean,
    )  # fmt: skip
    assert installed.returncode == 0, installed.stderr

    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([*args], capture_output=True, text=True, timeout=300, cwd=tmp_path, env=clean)

    where = run(str(py), "-c", "import quadsweep; print(quadsweep.__file__)")
    assert where.returncode == 0 and where.stdout.startswith(site), where.stdout + where.stderr
    assert run(str(env / "bin" / "sweep"), "--help").returncode == 0
    pid = run(str(env / "bin" / "sweep"), "pid")
    assert pid.returncode == 0 and "pid2" in pid.stdout, pid.stdout + pid.stderr
    assert run(str(py), "-m", "quadsweep", "--help").returncode == 0
    stl = run(str(py), "-c", "import stl")
    assert stl.returncode != 0 and "ModuleNotFoundError" in stl.stderr
