"""Shared fixtures and paths for the test suite."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parent / "data"  # test data, with its provenance (data/README.md)
GOLDEN = DATA / "golden" / "trajectory_cp_6"
ROOT = Path(__file__).resolve().parent.parent
# The grids a user runs (grids/) and the frozen grids of the recorded experiments
# (docs/experiments/NAME/grid.yaml), each by its name.
SHIPPED_GRIDS = {
    **{p.stem: p for p in (ROOT / "grids").glob("*.yaml")},
    **{p.parent.name: p for p in (ROOT / "docs" / "experiments").glob("*/grid.yaml")},
}
SMALL_TD3 = {"learning_starts": 50, "batch_size": 32, "buffer_size": 2000}  # a replay buffer of KB


def free_port() -> int:
    """A loopback port nobody listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# Ray tests that time nothing (no kill at a checkpoint, no overlap of trials asserted): they
# may share the machine with another runtime, as the docs' examples already do.
UNTIMED_RAY_MODULES = ("test_damaged_files", "test_disk_full", "test_falsify", "test_record")


def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist (``make test``: two processes, ``--dist loadgroup``) the tests that
    start a Ray runtime (marked ``ray``) and time what it does (kills at a checkpoint, trials
    overlapping) share one process and run one after another, as they would alone. The
    untimed ones form a second group, which runs beside the first with the rest."""
    for item in items:
        if item.get_closest_marker("ray"):
            untimed = item.module.__name__ in UNTIMED_RAY_MODULES
            item.add_marker(pytest.mark.xdist_group("ray-untimed" if untimed else "ray"))


@pytest.fixture(scope="session", autouse=True)
def _own_rate_cache(tmp_path_factory):
    """The dry run keeps what it measures for the machine (quadsweep.sweep.machine_rates): the tests
    keep theirs in a directory of their own, never in the user's cache."""
    import os

    before = os.environ.get("QUADSWEEP_CACHE_DIR")
    os.environ["QUADSWEEP_CACHE_DIR"] = str(tmp_path_factory.mktemp("rate_cache"))
    yield
    if before is None:
        os.environ.pop("QUADSWEEP_CACHE_DIR", None)
    else:
        os.environ["QUADSWEEP_CACHE_DIR"] = before


@pytest.fixture(scope="session")
def tiny_sweep_db(tmp_path_factory) -> Path:
    """An experiment database from real tiny trials: both PIDs and a TD3 with 2 checkpoints,
    each tested nominal and under motor failure on 3 short queries."""
    from quadsweep.pipeline.spec import EvalSpec, TrialSpec
    from quadsweep.pipeline.trial import run_trial
    from quadsweep.store.database import ingest

    out = tmp_path_factory.mktemp("tiny_sweep")
    ev = EvalSpec(queries=3, test_conditions=("nominal", "motor_failure"), horizon_s=2.0)
    td3 = TrialSpec(
        algo="td3",
        layers=(8,),
        total_steps=200,
        checkpoints=2,
        hyperparams={"learning_starts": 50, "batch_size": 32},
        eval=ev,
    )
    for spec in (TrialSpec(algo="pid2", eval=ev), TrialSpec(algo="pid1", eval=ev), td3):
        run_trial(spec, out, raise_errors=True)
    ingest(out)
    return out


@pytest.fixture(scope="session")
def golden_dir() -> Path:
    return GOLDEN


@pytest.fixture(scope="session")
def small_sweep(tmp_path_factory) -> tuple[Path, Path]:
    """A real sweep on Ray of a small grid (two TD3 seeds of 300 steps, 3 checkpoints, PID2)
    and its out dir, left as it ended: the reference the fault tests compare with. Only a
    test marked ``ray`` may use it (it starts a runtime)."""
    root = tmp_path_factory.mktemp("small_sweep")
    grid = {
        "name": "small",
        "axes": {"algo": ["td3"], "layers": [[8]], "seed": [0, 1]},
        "total_steps": 300,
        "checkpoints": 3,
        "hyperparams": {"td3": SMALL_TD3},
        "eval": {"queries": 3, "horizon_s": 2.0},
        "baselines": ["pid2"],
        "resources": {"workers": 1},
    }
    path, out, _ = run_grid(grid, root)
    return path, out


def run_grid(grid: dict, root: Path) -> tuple[Path, Path, list[str]]:
    """``grid`` written to ``root/grid.yaml`` and swept by ``sweep run`` in a process of its
    own into ``root/out``, which must succeed; the grid's path, the out dir and the command
    (to run it again)."""
    import subprocess
    import sys

    import yaml

    path = root / "grid.yaml"
    path.write_text(yaml.safe_dump(grid))
    out = root / "out"
    command = [sys.executable, "-m", "quadsweep", "run", str(path), "--out", str(out)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    return path, out, command
