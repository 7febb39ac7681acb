"""A trial's Parquet rows: the trials table's row, its hyperparameters, its evaluations and
episodes, its falsifications, and the traces asked for. Every path is
:class:`~quadsweep.store.outdir.OutDir`'s; every file is written atomically
(:mod:`quadsweep.store.atomic`), so a reader never sees half a file.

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

import os
import zipfile
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from quadsweep.store import schema as S
from quadsweep.store.atomic import exclusive_lock, write_parquet, write_text
from quadsweep.store.outdir import METRIC_KINDS, OutDir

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


# Kept for the writers outside the store (the plan, a worst case, the machine's rates).
write_text_atomic = write_text


def damage(path: Path) -> str | None:
    """Why a Parquet file cannot be read whole (cut short, empty, not Parquet); None if it can.
    Reads its footer only: what a crash or a full disk leaves is a file without one."""
    try:
        meta = pq.read_metadata(path)
    except FileNotFoundError:
        return None
    except (OSError, pa.ArrowException) as exc:
        return str(exc).splitlines()[0] or type(exc).__name__
    if meta.num_rows == 0 and Path(path).name == "trial.parquet":
        return "it holds no row"
    return None


def zip_damage(path: Path) -> str | None:
    """Why a zip (a checkpoint, a resume state) cannot be read whole; None if it can. Reads
    its directory only. A zip cut short loses its own directory, and what ``zipfile`` finds
    instead may be the directory of a zip stored inside it (a checkpoint's ``policy.pth`` is
    one): that one does not start at the file's first byte."""
    try:
        with zipfile.ZipFile(path) as z:
            members = z.infolist()
            start_dir = z.start_dir
    except FileNotFoundError:
        return None
    except (zipfile.BadZipFile, OSError) as exc:
        return f"not a readable zip ({exc})"
    if not members or min(m.header_offset for m in members) != 0:
        return "not a readable zip (cut short: its directory is not its own)"
    if any(m.header_offset + m.compress_size > start_dir for m in members):
        return "not a readable zip (a member runs past its directory)"
    return None


class Damage(NamedTuple):
    trial_id: str
    path: Path
    reason: str

    def line(self) -> str:
        return f"damaged: {self.path} (trial {self.trial_id}): {self.reason}"


def damaged_results(out: Path | OutDir, trial_id: str) -> list[Damage]:
    """Every result file of a trial that cannot be read whole."""
    od = OutDir(out)
    d = od.result_dir(trial_id)
    if not d.is_dir():
        return []
    found = []
    for entry in sorted(os.scandir(d), key=lambda e: e.name):
        if entry.name.endswith(".parquet") and not entry.name.startswith("."):
            if (reason := damage(Path(entry.path))) is not None:
                found.append(Damage(trial_id, Path(entry.path), reason))
    return found


def step_files(out: Path | OutDir, trial_id: str, kind: str) -> dict[int, Path]:
    """A trial's per-checkpoint files of one kind, by step."""
    return OutDir(out).metric_files(trial_id, kind)


def compacted_steps(out: Path | OutDir, trial_id: str, kind: str) -> set[int]:
    path = OutDir(out).metric_file(trial_id, kind)
    if not path.exists() or damage(path) is not None:  # a damaged file holds no step
        return set()
    return set(pq.read_table(path, columns=["checkpoint_step"]).column(0).to_pylist())


def metric_sources(out: Path | OutDir, trial_id: str, kind: str) -> list[Path]:
    """The files a reader takes the trial's rows of one kind from (the table above)."""
    own = {s: p for s, p in step_files(out, trial_id, kind).items() if damage(p) is None}
    whole = OutDir(out).metric_file(trial_id, kind)
    covered = compacted_steps(out, trial_id, kind)
    return ([whole] if covered else []) + [p for step, p in sorted(own.items()) if step not in covered]


def read_metric_table(
    out: Path | OutDir,
    trial_id: str,
    kind: str,
    columns: list[str] | None = None,
    sources: list[Path] | None = None,
) -> pa.Table | None:
    """Every row of one kind of a trial, all checkpoints (None: no rows yet); from
    ``sources`` if the caller has found them (:func:`metric_sources`)."""
    sources = metric_sources(out, trial_id, kind) if sources is None else sources
    if not sources:
        return None
    tables = [pq.read_table(p, columns=columns) for p in sources]
    return pa.concat_tables(tables, promote_options="default")


def checkpoint_files(out: Path, trial_id: str) -> list[Path]:
    """Every metric file of a trial: per-checkpoint and compacted."""
    od = OutDir(out)
    files = [p for kind in METRIC_KINDS for p in sorted(step_files(od, trial_id, kind).values())]
    whole = [od.metric_file(trial_id, k) for k in METRIC_KINDS]
    return files + [p for p in whole if p.exists()]


def compact(out: Path, trial_id: str) -> int:
    """Merge an ended trial's per-checkpoint files into one file per kind (episodes first),
    then remove the merged ones; the number of files removed. Idempotent; a crash at any
    point leaves files that read as the same rows (the table above)."""
    od = OutDir(out)
    if not od.result_dir(trial_id).is_dir():
        return 0
    merged: list[Path] = []
    # The trial's process compacts when it completes, the sweep's driver when it stops it:
    # the two may meet when a trial completes as it is being stopped.
    with exclusive_lock(OutDir(out).compact_lock(trial_id)):
        for kind in ("episodes", "evaluations"):
            own = step_files(od, trial_id, kind)
            if not own:
                continue
            table = read_metric_table(od, trial_id, kind)
            write_parquet(table, od.metric_file(trial_id, kind))
            merged += own.values()
        for path in merged:
            path.unlink(missing_ok=True)
    return len(merged)


def write_checkpoint(
    out: Path, trial_id: str, step: int, evaluations: list[dict], episodes: list[dict]
) -> None:
    """The rows of one checkpoint (all test conditions); episodes first, so that an
    evaluations file implies its episodes file."""
    od = OutDir(out)
    ep_tables = [to_table(S.EPISODES, e, len(e["episode"])) for e in episodes]
    write_parquet(pa.concat_tables(ep_tables), od.metric_file(trial_id, "episodes", step))
    ev = {k: [row[k] for row in evaluations] for k in S.EVALUATIONS}
    table = to_table(S.EVALUATIONS, ev, len(evaluations))
    write_parquet(table, od.metric_file(trial_id, "evaluations", step))


def write_trace(out: Path, trial_id: str, step: int, condition: str, trace) -> None:
    write_parquet(trace_table(trace), OutDir(out).trace(trial_id, step, condition))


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
    """The checkpoints whose evaluation is whole: rows of every metric kind (a step whose
    episode rows went, with a damaged file, is evaluated again)."""
    held = [set(step_files(out, trial_id, k)) | compacted_steps(out, trial_id, k) for k in METRIC_KINDS]
    return set.intersection(*held)


def read_evaluations(out: Path, trial_id: str) -> list[dict]:
    """Every evaluation row of a trial, in step order."""
    table = read_metric_table(out, trial_id, "evaluations")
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
    write_parquet(to_table(S.HYPERPARAMS, data, len(names)), OutDir(out).hyperparams(trial_id))


def write_trial(out: Path, row: dict) -> None:
    write_parquet(to_table(S.TRIALS, row, 1), OutDir(out).trial_row(row["trial_id"]))


def read_trial_row(out: Path | OutDir, trial_id: str) -> dict | None:
    """A trial's row as its last run wrote it; None if it never ran, or if the file is
    damaged (:func:`damaged_results` names it, and a re-run writes it anew)."""
    path = OutDir(out).trial_row(trial_id)
    if not path.exists() or damage(path) is not None:
        return None
    return pq.read_table(path).to_pylist()[0]


def read_trial_rows(out: Path | OutDir) -> dict[str, dict]:
    """Every trial's row, by trial id (trials without one are left out)."""
    od = OutDir(out)
    return {tid: row for tid in od.trial_ids() if (row := read_trial_row(od, tid)) is not None}


def last_evaluated(out: Path | OutDir, trial_id: str) -> tuple[list[dict], float | None]:
    """The evaluation rows of a trial's last evaluated checkpoint (step, test_condition,
    stl_score), and when they were written (None: no checkpoint yet)."""
    columns = ["checkpoint_step", "test_condition", "stl_score"]
    sources = metric_sources(out, trial_id, "evaluations")
    table = read_metric_table(out, trial_id, "evaluations", columns, sources)
    if table is None or not table.num_rows:
        return [], None
    rows = table.to_pylist()
    step = max(r["checkpoint_step"] for r in rows)
    mtime = max(p.stat().st_mtime for p in sources)
    return [r for r in rows if r["checkpoint_step"] == step], mtime


def remove_checkpoint_rows(out: Path, trial_id: str) -> None:
    """Drop a trial's metric files (after a failure: no partial rows survive)."""
    for path in checkpoint_files(out, trial_id):
        path.unlink(missing_ok=True)


def read_test_evaluation(
    out: Path, trial_id: str, step: int, condition: str, severity: float | None, seed: int
) -> dict | None:
    """A kept test-query evaluation (quadsweep.pipeline.heldout); None if not kept."""
    path = OutDir(out).test_evaluation(trial_id, step, condition, severity, seed)
    return pq.read_table(path).to_pylist()[0] if path.exists() else None


def write_test_evaluation(
    out: Path, trial_id: str, step: int, condition: str, severity: float | None, seed: int, metrics: dict
) -> None:
    """One test-query evaluation's metrics, as a one-row table of the evaluation's own columns."""
    row = {k: [v] for k, v in metrics.items()}
    write_parquet(pa.table(row), OutDir(out).test_evaluation(trial_id, step, condition, severity, seed))


FALSIFICATION_FILE = "falsification.parquet"


def read_falsification(out: Path, trial_id: str) -> list[dict]:
    path = OutDir(out).falsification(trial_id)
    return pq.read_table(path).to_pylist() if path.exists() else []


def write_falsification(out: Path, trial_id: str, rows: list[dict]) -> None:
    """Every falsification row of a trial (the earlier ones included), in one file."""
    write_parquet(
        to_table(S.FALSIFICATION, _columns(rows, S.FALSIFICATION), len(rows)),
        OutDir(out).falsification(trial_id),
    )


def _columns(rows: list[dict], columns: dict[str, str]) -> dict[str, list]:
    return {c: [r[c] for r in rows] for c in columns}
