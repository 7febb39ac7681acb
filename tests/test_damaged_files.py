"""Damaged files, through the CLI: a truncated Parquet file, a checkpoint zip cut short, an
empty trial row and a file of garbage, spread over a sweep's trials, are each named with
their trial in one line by ``sweep status`` and ``sweep ingest`` (which loads every other
file), and one ``sweep run`` re-creates them all: the database ends as a sweep that never
met them."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from quadsweep.store.database import read_rows

pytestmark = pytest.mark.ray  # the shared sweep and the re-run start a Ray runtime

ROWS = (
    "SELECT trial_id, checkpoint_step, test_condition, ok_rise, ok_offset, ok_overshoot, chatter "
    "FROM evaluations ORDER BY ALL"
)


def sweep(*args: str) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "quadsweep", *args]
    return subprocess.run(command, capture_output=True, text=True, timeout=600)


def trials_of(out: Path) -> tuple[str, str, str]:
    """The two learned trials and the PID's, in trial-id order."""
    rows = read_rows(out, "SELECT trial_id, algo FROM trials ORDER BY algo, trial_id")
    pid = [r["trial_id"] for r in rows if r["algo"] == "pid2"]
    learned = [r["trial_id"] for r in rows if r["algo"] == "td3"]
    return learned[0], learned[1], pid[0]


def test_damaged_files_are_named_and_re_created_and_nothing_else_is_lost(small_sweep, tmp_path):
    grid, clean = small_sweep
    out = tmp_path / "out"
    shutil.copytree(clean, out, ignore=shutil.ignore_patterns(".ray*", "ray_results"))
    a, b, pid = trials_of(clean)
    damaged = {  # kind -> (file, its trial)
        "truncated parquet": (out / "results" / a / "evaluations.parquet", a),
        "zip cut short": (out / "trials" / a / "checkpoints" / "step_200.zip", a),
        "garbage": (out / "results" / b / "episodes.parquet", b),
        "empty trial row": (out / "results" / pid / "trial.parquet", pid),
    }
    for kind, (path, _) in damaged.items():
        data = path.read_bytes()
        if kind == "empty trial row":
            path.write_bytes(b"")
        elif kind == "garbage":
            path.write_bytes(b"\x00garbage" * 64)
        else:
            path.write_bytes(data[: len(data) // 2])

    status = sweep("status", str(out), "--json")
    assert status.returncode == 0, status.stderr
    lines = json.loads(status.stdout)["damaged"]
    assert len(lines) == 4
    for kind, (path, trial) in damaged.items():
        assert any(str(path) in ln and trial in ln for ln in lines), kind

    ingested = sweep("ingest", str(out))  # leaves the Parquet ones out, names them, loads the rest
    assert ingested.returncode == 0, ingested.stderr
    named = [ln for ln in ingested.stderr.splitlines() if ln.startswith("damaged:")]
    parquet = {k: v for k, v in damaged.items() if v[0].suffix == ".parquet"}
    assert len(named) == len(parquet)
    for kind, (path, trial) in parquet.items():
        assert any(str(path) in ln and trial in ln for ln in named), kind
    # b's evaluations are whole: its 3 checkpoints load beside its damaged episodes
    loaded = read_rows(out, f"SELECT count(*) AS n FROM evaluations WHERE trial_id = '{b}'")
    assert loaded[0]["n"] == 3

    again = sweep("run", str(grid), "--out", str(out))
    assert again.returncode == 0, again.stdout + again.stderr
    assert json.loads(sweep("status", str(out), "--json").stdout)["damaged"] == []
    assert read_rows(out, ROWS) == read_rows(clean, ROWS)
    episodes = "SELECT * FROM episodes ORDER BY ALL"
    assert list(map(repr, read_rows(out, episodes))) == list(map(repr, read_rows(clean, episodes)))  # NaN
    assert read_rows(out, "SELECT status, count(*) AS n FROM trials GROUP BY 1") == [
        {"status": "completed", "n": 3}
    ]
