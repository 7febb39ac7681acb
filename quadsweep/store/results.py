"""Parquet result files of a trial: written under a temporary name, then renamed, so a
reader never sees half a file.

Layout: ``<out>/results/<trial_id>/trial.parquet`` (one row of the trials table),
``evaluations_<step>.parquet`` and ``episodes_<step>.parquet`` per checkpoint while the
trial runs, ``hyperparams.parquet``, and ``falsification.parquet`` when the grid asks for one.

A trial that ends (completed, or stopped by the scheduler) is compacted (:func:`compact`):
its per-checkpoint files become one ``evaluations.parquet`` and one ``episodes.parquet``, so
that a study's tree holds a few files per trial, not two per checkpoint (DuckDB and Arrow
pay about a millisecond per file, whatever it holds). A reader takes a step's rows from the
compacted file when it has the step, else from the step's own file:

| files present | a step's rows come from |
|---|---|
| per-checkpoint only (running) | ``<kind>_<step>.parquet`` |
| compacted only (ended) | ``<kind>.parquet`` |
| both (a crash mid-compaction; a checkpoint after it) | the compacted file for its steps, else its own |
"""

from __future__ import annotations

import fcntl
import os
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from quadsweep.store import schema as S

_ARROW = {
    "VARCHAR": pa.string(),
    "BIGINT": pa.int64(),
    "INTEGER": pa.int32(),
    "DOUBLE": pa.float64(),
    "TIMESTAMP": pa.timestamp("us"),
}


def arrow_schema(columns: dict[str, str]) -> pa.Schema:
    return pa.schema([(name, _ARROW[kind]) for name, kind in columns.items()])


def to_table(columns: dict[str, str], data: dict[str, object], n_rows: int) -> pa.Table:
    """An Arrow table with exactly the schema's columns; scalars are repeated."""
    missing = set(columns) - set(data)
    extra = set(data) - set(columns)
    if missing or extra:  # our own rows against our own schema: a bug, never bad input
        raise RuntimeError(f"rows do not match the schema: missing {sorted(missing)}, extra {sorted(extra)}")
    arrays = []
    for name, kind in columns.items():
        value = data[name]
        if np.ndim(value) == 0:
            value = [value] * n_rows
        arrays.append(
            pa.array(list(value) if kind == "TIMESTAMP" else np.asarray(value).tolist(), type=_ARROW[kind])
        )
    return pa.Table.from_arrays(arrays, schema=arrow_schema(columns))


def write_atomic(table: pa.Table, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)


def write_text_atomic(path: Path, text: str) -> None:
    """Text written to a temporary name (this process's) and renamed: a reader never sees
    half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def trial_dir(out: Path, trial_id: str) -> Path:
    return Path(out) / "results" / trial_id


METRIC_KINDS = ("evaluations", "episodes")  # a trial's two kinds of metric file


def compacted_path(d: Path, kind: str) -> Path:
    return Path(d) / f"{kind}.parquet"


def step_of(name: str) -> int | None:
    """The checkpoint of an ``evaluations_<step>`` or ``episodes_<step>`` file; None otherwise."""
    kind, _, step = name.removesuffix(".parquet").partition("_")
    return int(step) if kind in METRIC_KINDS and step.isdigit() else None


def step_files(d: Path, kind: str) -> dict[int, Path]:
    """A trial directory's per-checkpoint files of one kind, by step."""
    return {step_of(p.name): p for p in Path(d).glob(f"{kind}_*.parquet") if step_of(p.name) is not None}


def compacted_steps(d: Path, kind: str) -> set[int]:
    path = compacted_path(d, kind)
    if not path.exists():
        return set()
    return set(pq.read_table(path, columns=["checkpoint_step"]).column(0).to_pylist())


def metric_sources(d: Path, kind: str) -> list[Path]:
    """The files a reader takes the trial's rows of one kind from (the table above)."""
    own = step_files(d, kind)
    whole = compacted_path(d, kind)
    if not own:  # an ended trial: its compacted file alone, not opened here
        return [whole] if whole.exists() else []
    covered = compacted_steps(d, kind)
    return ([whole] if covered else []) + [p for step, p in sorted(own.items()) if step not in covered]


def read_metric_table(d: Path, kind: str, columns: list[str] | None = None) -> pa.Table | None:
    """Every row of one kind of a trial directory, all checkpoints (None: no rows yet)."""
    sources = metric_sources(d, kind)
    if not sources:
        return None
    tables = [pq.read_table(p, columns=columns) for p in sources]
    return pa.concat_tables(tables, promote_options="default")


def checkpoint_files(out: Path, trial_id: str) -> list[Path]:
    """Every metric file of a trial: per-checkpoint and compacted."""
    d = trial_dir(out, trial_id)
    files = [p for kind in METRIC_KINDS for p in sorted(step_files(d, kind).values())]
    return files + [compacted_path(d, k) for k in METRIC_KINDS if compacted_path(d, k).exists()]


@contextmanager
def exclusive_lock(path: Path):
    """Hold an exclusive ``flock`` on ``path`` (created if missing), across processes; the
    kernel drops it when its holder dies."""
    with open(path, "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def compact(out: Path, trial_id: str) -> int:
    """Merge an ended trial's per-checkpoint files into one file per kind (episodes first),
    then remove the merged ones; the number of files removed. Idempotent; a crash at any
    point leaves files that read as the same rows (the table above)."""
    d = trial_dir(out, trial_id)
    if not d.is_dir():
        return 0
    merged: list[Path] = []
    # The trial's process compacts when it completes, the sweep's driver when it stops it:
    # the two may meet when a trial completes as it is being stopped.
    with exclusive_lock(d / ".compact.lock"):
        for kind in ("episodes", "evaluations"):
            own = step_files(d, kind)
            if not own:
                continue
            table = read_metric_table(d, kind)
            write_atomic(table, compacted_path(d, kind))
            merged += own.values()
        for path in merged:
            path.unlink(missing_ok=True)
    return len(merged)


def write_checkpoint(
    out: Path, trial_id: str, step: int, evaluations: list[dict], episodes: list[dict]
) -> None:
    """The rows of one checkpoint (all test conditions); episodes first, so that an
    evaluations file implies its episodes file."""
    ep_tables = [to_table(S.EPISODES, e, len(e["episode"])) for e in episodes]
    d = trial_dir(out, trial_id)
    write_atomic(pa.concat_tables(ep_tables), d / f"episodes_{step}.parquet")
    ev = {k: [row[k] for row in evaluations] for k in S.EVALUATIONS}
    write_atomic(to_table(S.EVALUATIONS, ev, len(evaluations)), d / f"evaluations_{step}.parquet")


def trace_path(out: Path, trial_id: str, step: int, condition: str) -> Path:
    return Path(out) / "traces" / trial_id / f"step_{step}_{condition}.parquet"


TRACE_STATE = ("z", "u", "v", "w", "phi", "theta", "psi", "p", "q", "r")


def trace_table(trace) -> pa.Table:
    """A rollout trace in long form: one row per (episode, sample)."""
    n, m = trace.p.shape
    cols = {"episode": np.repeat(np.arange(n), m), "t": np.tile(trace.t, n)}
    for i, name in enumerate(TRACE_STATE):
        cols[name] = trace.state[:, :, i].ravel()
    for i, axis in enumerate("pqr"):
        cols[f"query_{axis}"] = trace.query[:, :, i].ravel()
    for i, name in enumerate(("cmd_thrust", "cmd_phi", "cmd_theta", "cmd_psi")):
        cols[name] = trace.commands[:, :, i].ravel()
    for i, axis in enumerate("xyz"):
        cols[f"wind_{axis}"] = trace.wind[:, :, i].ravel()
    cols["failure_factor"] = np.repeat(trace.failure_factor, m)
    return pa.table(cols)


def evaluated_steps(out: Path, trial_id: str) -> set[int]:
    d = trial_dir(out, trial_id)
    return set(step_files(d, "evaluations")) | compacted_steps(d, "evaluations")


def read_evaluations(out: Path, trial_id: str) -> list[dict]:
    """Every evaluation row of a trial, in step order."""
    table = read_metric_table(trial_dir(out, trial_id), "evaluations")
    rows = table.to_pylist() if table is not None else []
    return sorted(rows, key=lambda r: r["checkpoint_step"])


def write_hyperparams(out: Path, trial_id: str, hyperparams: dict) -> None:
    """The trial's hyperparameters, one row each (``hyperparams.parquet``)."""
    names = sorted(hyperparams)
    values = [float(v) if isinstance(v, int | float) else None for v in (hyperparams[n] for n in names)]
    data = {
        "trial_id": trial_id,
        "name": names,
        "value": values,
        "text": [str(hyperparams[n]) for n in names],
    }
    write_atomic(to_table(S.HYPERPARAMS, data, len(names)), trial_dir(out, trial_id) / "hyperparams.parquet")


def write_trial(out: Path, row: dict) -> None:
    write_atomic(to_table(S.TRIALS, row, 1), trial_dir(out, row["trial_id"]) / "trial.parquet")


def remove_checkpoint_rows(out: Path, trial_id: str) -> None:
    """Drop a trial's metric files (after a failure: no partial rows survive)."""
    for path in checkpoint_files(out, trial_id):
        path.unlink(missing_ok=True)


FALSIFICATION_FILE = "falsification.parquet"


def falsification_path(out: Path, trial_id: str) -> Path:
    return trial_dir(out, trial_id) / FALSIFICATION_FILE


def read_falsification(out: Path, trial_id: str) -> list[dict]:
    path = falsification_path(out, trial_id)
    return pq.read_table(path).to_pylist() if path.exists() else []


def write_falsification(out: Path, trial_id: str, rows: list[dict]) -> None:
    """Every falsification row of a trial (the earlier ones included), in one file."""
    write_atomic(
        to_table(S.FALSIFICATION, _columns(rows, S.FALSIFICATION), len(rows)),
        falsification_path(out, trial_id),
    )


def _columns(rows: list[dict], columns: dict[str, str]) -> dict[str, list]:
    return {c: [r[c] for r in rows] for c in columns}
