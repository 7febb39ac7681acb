"""Damaged files, through the CLI: a truncated Parquet file, a checkpoint zip cut short, an
empty trial row and a file of garbage are each named with their trial in one line by
``sweep status`` and ``sweep ingest`` (which loads every other file), and the same
``sweep run`` re-creates them: the database ends as a sweep that never met them."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from test_disk_full import SMALL

from quadsweep.store.database import read_rows

pytestmark = pytest.mark.ray  # the fixture's sweep and each re-run start a Ray runtime

ROWS = (
    "SELECT trial_id, checkpoint_step, test_condition, ok_rise, ok_offset, ok_overshoot, chatter "
    "FROM evaluations ORDER BY ALL"
)


def sweep(*args: str) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "quadsweep", *args]
    return subprocess.run(command, capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def swept(tmp_path_factory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("damaged")
    grid = {
        "name": "damaged",
        "axes": {"algo": ["td3"], "layers": [[8]], "seed": [0, 1]},
        "total_steps": 300,
        "checkpoints": 3,
        "hyperparams": {"td3": SMALL},
        "eval": {"queries": 3, "horizon_s": 2.0},
        "baselines": ["pid2"],
        "resources": {"workers": 1},
    }
    path = root / "grid.yaml"
    path.write_text(yaml.safe_dump(grid))
    out = root / "out"
    done = sweep("run", str(path), "--out", str(out))
    assert done.returncode == 0, done.stdout + done.stderr
    return path, out


def learned_trial(out: Path) -> str:
    rows = read_rows(out, "SELECT trial_id FROM trials WHERE algo = 'td3' ORDER BY trial_id")
    return rows[0]["trial_id"]


def damage_kinds(out: Path, trial: str) -> dict[str, Path]:
    return {
        "truncated parquet": out / "results" / trial / "evaluations.parquet",
        "zip cut short": out / "trials" / trial / "checkpoints" / "step_200.zip",
        "empty trial row": out / "results" / trial / "trial.parquet",
        "garbage": out / "results" / trial / "episodes.parquet",
    }


@pytest.mark.parametrize("kind", ["truncated parquet", "zip cut short", "empty trial row", "garbage"])
def test_a_damaged_file_is_named_and_re_created_and_nothing_else_is_lost(swept, tmp_path, kind):
    grid, clean = swept
    out = tmp_path / "out"
    shutil.copytree(clean, out, ignore=shutil.ignore_patterns(".ray*", "ray_results"))
    trial = learned_trial(clean)
    path = damage_kinds(out, trial)[kind]
    data = path.read_bytes()
    if kind == "empty trial row":
        path.write_bytes(b"")
    elif kind == "garbage":
        path.write_bytes(b"\x00garbage" * 64)
    else:
        path.write_bytes(data[: len(data) // 2])

    status = sweep("status", str(out), "--json")
    assert status.returncode == 0, status.stderr
    damaged = json.loads(status.stdout)["damaged"]
    assert len(damaged) == 1 and str(path) in damaged[0] and trial in damaged[0]
    if path.suffix == ".parquet":  # the ingest leaves it out, names it, and loads the rest
        ingested = sweep("ingest", str(out))
        assert ingested.returncode == 0, ingested.stderr
        (line,) = [ln for ln in ingested.stderr.splitlines() if ln.startswith("damaged:")]
        assert str(path) in line and trial in line
        others = read_rows(out, f"SELECT count(*) AS n FROM evaluations WHERE trial_id != '{trial}'")
        assert others[0]["n"] == 3 + 1  # the other learned trial's 3 checkpoints, and PID2's one
    again = sweep("run", str(grid), "--out", str(out))
    assert again.returncode == 0, again.stdout + again.stderr
    assert json.loads(sweep("status", str(out), "--json").stdout)["damaged"] == []
    assert read_rows(out, ROWS) == read_rows(clean, ROWS)
    assert read_rows(out, "SELECT status, count(*) AS n FROM trials GROUP BY 1") == [
        {"status": "completed", "n": 3}
    ]
