"""A full disk loses nothing (``quadsweep.store.atomic.DiskFull``): a write that finds no
space ends the trial or the sweep with one line naming the filesystem and what it needs,
leaves no half-written file, and the same command, once there is room, completes with the
rows of a run that never met it; at every write of a trial and of the ingest, and on a real
size-limited filesystem through ``sweep run``."""

from __future__ import annotations

import errno
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import SMALL_TD3 as SMALL
from test_pipelines import tiny_spec
from test_resume_identity import rows

from quadsweep.pipeline.trial import run_trial
from quadsweep.pipeline.trial_state import previous_status
from quadsweep.store.atomic import DiskFull
from quadsweep.store.database import ingest, read_rows


def spec_of(**kw):
    return tiny_spec("td3", total_steps=300, checkpoints=3, hyperparams=SMALL, **kw)


@pytest.fixture(scope="module")
def clean_rows(tmp_path_factory):
    out = tmp_path_factory.mktemp("clean")
    spec = spec_of()
    run_trial(spec, out, raise_errors=True, curves=False)
    return rows(out, spec)


def full_at(monkeypatch, name: str, times: int = 1):
    """The ``times``-th rename onto a file called ``name`` fails as a full disk does."""
    real = os.replace
    seen = []

    def replace(src, dst):
        if Path(dst).name == name:
            seen.append(dst)
            if len(seen) == times:
                raise OSError(errno.ENOSPC, "No space left on device", str(src))
        return real(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    return lambda: monkeypatch.setattr(os, "replace", real)


def leftovers(out: Path) -> list[Path]:
    return [p for p in out.rglob(".*") if p.is_file() and ".tmp" in p.name]


# A checkpoint zip, a resume state's commit, a replay buffer, a checkpoint's rows, the
# trial's row, the compacted rows at its end: each write path of a trial.
@pytest.mark.parametrize(
    "name",
    [
        "step_200.zip",
        "resume_100.zip",
        "replay_buffer_200.pkl",
        "evaluations_200.parquet",
        "trial.parquet",
        "episodes.parquet",
    ],
)
def test_a_full_disk_at_any_write_of_a_trial_loses_nothing(tmp_path, monkeypatch, clean_rows, name):
    spec = spec_of()
    undo = full_at(monkeypatch, name, times=2 if name == "trial.parquet" else 1)
    with pytest.raises(DiskFull) as info:
        run_trial(spec, tmp_path, raise_errors=True, curves=False)
    undo()
    message = str(info.value)
    assert "\n" not in message and "no space left on the filesystem of" in message
    assert "run the same command again" in message
    assert previous_status(tmp_path, spec.trial_id)[0] == "running"  # not failed: resumable
    assert not leftovers(tmp_path)  # no half-written file
    result = run_trial(spec, tmp_path, raise_errors=True, curves=False)
    assert result.status == "completed"
    assert rows(tmp_path, spec) == clean_rows  # nothing lost, nothing twice


def test_a_full_disk_at_the_ingest_loses_nothing(tmp_path, monkeypatch):
    import duckdb

    spec = spec_of()
    run_trial(spec, tmp_path, raise_errors=True, curves=False)
    real = duckdb.connect

    def connect(path, *args, **kwargs):
        raise duckdb.IOException(f'IO Error: Could not write file "{path}": No space left on device')

    monkeypatch.setattr(duckdb, "connect", connect)
    with pytest.raises(DiskFull, match="the experiment database"):
        ingest(tmp_path)
    monkeypatch.setattr(duckdb, "connect", real)
    assert ingest(tmp_path).evaluations == 3 * 2
    assert read_rows(tmp_path, "SELECT count(*) AS n FROM evaluations")[0]["n"] == 6


def _mounted(path: Path, size_kb: int) -> bool:
    path.mkdir(parents=True, exist_ok=True)
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size_kb}k", "tmpfs", str(path)], capture_output=True
    )
    return done.returncode == 0


def _size_kb(out: Path) -> int:
    """The sweep's own files (Ray's logs, folded under .ray, left out)."""
    files = [p for p in out.rglob("*") if p.is_file() and not p.is_symlink() and ".ray" not in p.parts]
    return sum(p.stat().st_size for p in files) // 1024


@pytest.mark.slow
@pytest.mark.ray
def test_a_sweep_on_a_filesystem_that_fills_resumes_once_there_is_room(tmp_path, small_sweep):
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("a size-limited tmpfs needs root and mount(8)")
    path, reference = small_sweep
    # A path too long for Ray's sockets: its session files go to the system temp dir, so
    # only the sweep's own files are on the small filesystem.
    deep = "d" * 60

    def sweep(out: Path):
        return subprocess.run(
            [sys.executable, "-m", "quadsweep", "run", str(path), "--out", str(out)],
            capture_output=True,
            text=True,
            timeout=600,
        )

    mount = tmp_path / "small"
    if not _mounted(mount, max(64, _size_kb(reference) // 2)):
        pytest.skip("this machine refuses a tmpfs mount")
    try:
        out = mount / deep / "out"
        first = sweep(out)
        assert first.returncode == 4, first.stdout + first.stderr
        (line,) = [ln for ln in first.stderr.splitlines() if ln.startswith("error:")]
        assert f"no space left on the filesystem of {mount}" in line and "Traceback" not in first.stderr
        assert not leftovers(out)
        subprocess.run(["mount", "-o", "remount,size=200m", str(mount)], check=True)
        again = sweep(out)
        assert again.returncode == 0, again.stdout + again.stderr
        query = (
            "SELECT trial_id, checkpoint_step, test_condition, ok_rise, ok_offset, ok_overshoot, "
            "chatter FROM evaluations ORDER BY ALL"
        )
        assert read_rows(out, query) == read_rows(reference, query)
        assert read_rows(out, "SELECT count(*) AS n FROM trials")[0]["n"] == 3
    finally:
        subprocess.run(["umount", "-l", str(mount)], capture_output=True)
