"""Every path of a sweep's out dir, in one place: no other module builds one.

```text
<out>/
  sweep.duckdb              the experiment database (one writer: quadsweep.store.database)
  sweep.json                the plan: trials, steps, workers (sweep status reads it)
  driver.jsonl              the driver's own record: each ingest's time, its memory
  .sweep.lock               the live sweep's flock (quadsweep.sweep.ownership)
  .sweep.duckdb.lock        the database writer's flock
  results/<trial_id>/       a trial's Parquet rows (quadsweep.store.results)
    trial.parquet  hyperparams.parquet  falsification.parquet
    evaluations_<step>.parquet  episodes_<step>.parquet    while it runs
    evaluations.parquet  episodes.parquet                  once it ended (compacted)
  trials/<trial_id>/        what a trial trains: its spec, checkpoints and curves
    spec.json  error.log  tensorboard/
    checkpoints/step_<step>.zip  replay_buffer_<step>.pkl  resume_<step>.npz
  traces/<trial_id>/step_<step>_<condition>.parquet        evaluation traces, when asked
  test_evaluations/<trial_id>/step_<step>_<condition>_<severity>_seed<seed>.parquet
                            a checkpoint judged on fresh test queries, kept for the report
  ray_results/  .ray/  .ray-auth/token  .cache/            Ray Tune's and the libraries' own
```

A trial's results and its training files live apart on purpose: a reader (the database,
``sweep status``, the report) scans ``results/`` and never opens a checkpoint.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

DATABASE = "sweep.duckdb"
PLAN = "sweep.json"
DRIVER_LOG = "driver.jsonl"
METRIC_KINDS = ("evaluations", "episodes")  # a trial's two kinds of metric file
_CHECKPOINT = re.compile(r"^step_(\d+)\.zip$")


class OutDir:
    """A sweep's out dir: its paths, and the listings every reader shares."""

    def __init__(self, root: str | Path):
        self.root = Path(root)

    def __repr__(self) -> str:
        return f"OutDir({str(self.root)!r})"

    def __fspath__(self) -> str:
        return str(self.root)

    # --- the sweep's own files ---
    @property
    def database(self) -> Path:
        return self.root / DATABASE

    @property
    def database_lock(self) -> Path:
        return self.root / ".sweep.duckdb.lock"

    @property
    def owner_lock(self) -> Path:
        return self.root / ".sweep.lock"

    @property
    def plan(self) -> Path:
        return self.root / PLAN

    @property
    def driver_log(self) -> Path:
        return self.root / DRIVER_LOG

    @property
    def ray_results(self) -> Path:
        return self.root / "ray_results"

    @property
    def ray_temp(self) -> Path:
        return self.root / ".ray"

    def ray_temp_archive(self, stamp: str) -> Path:
        return self.root / f".ray-{stamp}"

    @property
    def ray_token(self) -> Path:
        return self.root / ".ray-auth" / "token"

    def cache(self, name: str) -> Path:
        return self.root / ".cache" / name

    @property
    def results(self) -> Path:
        return self.root / "results"

    @property
    def trials(self) -> Path:
        return self.root / "trials"

    # --- a trial's results (read by the store's readers) ---
    def result_dir(self, trial_id: str) -> Path:
        return self.results / trial_id

    def trial_row(self, trial_id: str) -> Path:
        return self.result_dir(trial_id) / "trial.parquet"

    def hyperparams(self, trial_id: str) -> Path:
        return self.result_dir(trial_id) / "hyperparams.parquet"

    def falsification(self, trial_id: str) -> Path:
        return self.result_dir(trial_id) / "falsification.parquet"

    def metric_file(self, trial_id: str, kind: str, step: int | None = None) -> Path:
        """``<kind>_<step>.parquet`` while a trial runs, ``<kind>.parquet`` (step None) once compacted."""
        name = f"{kind}.parquet" if step is None else f"{kind}_{step}.parquet"
        return self.result_dir(trial_id) / name

    def metric_files(self, trial_id: str, kind: str) -> dict[int, Path]:
        """A trial's per-checkpoint files of one kind, by step."""
        d = self.result_dir(trial_id)
        if not d.is_dir():
            return {}
        found = {}
        for entry in os.scandir(d):
            step = step_of(entry.name)
            if step is not None and entry.name.startswith(kind + "_"):
                found[step] = Path(entry.path)
        return found

    def compact_lock(self, trial_id: str) -> Path:
        return self.result_dir(trial_id) / ".compact.lock"

    def trial_ids(self) -> list[str]:
        """Every trial that has a results directory, sorted."""
        if not self.results.is_dir():
            return []
        return sorted(e.name for e in os.scandir(self.results) if e.is_dir())

    # --- a trial's training files ---
    def trained_ids(self) -> list[str]:
        """Every trial that has a training directory, sorted."""
        if not self.trials.is_dir():
            return []
        return sorted(e.name for e in os.scandir(self.trials) if e.is_dir())

    def trial_dir(self, trial_id: str) -> Path:
        return self.trials / trial_id

    def spec_file(self, trial_id: str) -> Path:
        return self.trial_dir(trial_id) / "spec.json"

    def error_log(self, trial_id: str) -> Path:
        return self.trial_dir(trial_id) / "error.log"

    def curves(self, trial_id: str) -> Path:
        return self.trial_dir(trial_id) / "tensorboard"

    def checkpoints(self, trial_id: str) -> Path:
        return self.trial_dir(trial_id) / "checkpoints"

    def checkpoint(self, trial_id: str, step: int) -> Path:
        return checkpoint_file(self.checkpoints(trial_id), step)

    def checkpoint_steps(self, trial_id: str) -> dict[int, Path]:
        """A trial's saved checkpoints by step, in step order."""
        return checkpoints_in(self.checkpoints(trial_id))

    def test_evaluation(
        self, trial_id: str, step: int, condition: str, severity: float | None, seed: int
    ) -> Path:
        """A checkpoint's evaluation on the test queries of ``seed`` (quadsweep.pipeline.heldout)."""
        sev = "default" if severity is None else f"{severity:g}"
        return self.root / "test_evaluations" / trial_id / f"step_{step}_{condition}_{sev}_seed{seed}.parquet"

    def trace(self, trial_id: str, step: int, condition: str) -> Path:
        return self.root / "traces" / trial_id / f"step_{step}_{condition}.parquet"


def user_cache() -> Path:
    """quadsweep's cache outside any out dir (the machine's rates, merged records):
    ``$QUADSWEEP_CACHE_DIR``, else ``$XDG_CACHE_HOME/quadsweep`` (``~/.cache/quadsweep``)."""
    root = os.environ.get("QUADSWEEP_CACHE_DIR")
    if root:
        return Path(root)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "quadsweep"


def step_of(name: str) -> int | None:
    """The checkpoint of an ``evaluations_<step>.parquet`` or ``episodes_<step>.parquet`` file
    name; None for any other."""
    if not name.endswith(".parquet"):
        return None
    kind, _, step = name.removesuffix(".parquet").partition("_")
    return int(step) if kind in METRIC_KINDS and step.isdigit() else None


def is_metric_file(name: str) -> bool:
    """A per-checkpoint or compacted metric file's name."""
    return step_of(name) is not None or name in {f"{kind}.parquet" for kind in METRIC_KINDS}


def checkpoint_file(directory: Path, step: int) -> Path:
    """A checkpoint directory's zip of ``step``."""
    return Path(directory) / f"step_{step}.zip"


def resume_files(directory: Path, step: int) -> tuple[Path, Path, Path]:
    """A checkpoint directory's resume state at ``step``: (model zip, replay buffer, the rest)."""
    d = Path(directory)
    return d / f"resume_{step}.zip", d / f"replay_buffer_{step}.pkl", d / f"resume_{step}.pkl"


RESUME_FILE = re.compile(r"^\.?(resume_\d+(\.tmp)?\.(zip|pkl)|replay_buffer_\d+\.pkl)(\.tmp)?$")
_RESUME_ZIP = re.compile(r"^resume_(\d+)\.zip$")


def resume_steps(directory: Path) -> list[int]:
    """The steps of a checkpoint directory's committed resume states (their zips)."""
    if not Path(directory).is_dir():
        return []
    return sorted(int(m.group(1)) for e in os.scandir(directory) if (m := _RESUME_ZIP.match(e.name)))


def checkpoints_in(directory: Path) -> dict[int, Path]:
    """The checkpoint zips of a checkpoint directory by step, in step order."""
    if not Path(directory).is_dir():
        return {}
    found = {}
    for entry in os.scandir(directory):
        m = _CHECKPOINT.match(entry.name)
        if m:
            found[int(m.group(1))] = Path(entry.path)
    return dict(sorted(found.items()))


def out_dir_of_checkpoint(path: str | Path) -> tuple[OutDir, str] | None:
    """(out dir, trial_id) of a checkpoint zip that lies in an out dir's layout; None otherwise."""
    path = Path(path).resolve()
    if path.parent.name != "checkpoints" or path.parent.parent.parent.name != "trials":
        return None
    return OutDir(path.parents[3]), path.parent.parent.name
