"""The experiment database: one writer builds ``<out>/sweep.duckdb`` from the Parquet files.

Ingestion takes an exclusive lock (one writer, even across processes) and brings each
changed trial up to date inside one transaction per ingest (idempotent: ingesting again never
duplicates a row); it loads the metric rows of running, completed and stopped trials (a
running trial's checkpoints are live; a failed trial has none). It reads only what changed:

| level | skipped when | else |
|---|---|---|
| trial directory | its mtime is the one recorded (every write renames a file into it) | compare its files |
| ``trial``, ``hyperparams``, ``falsification`` file | size and mtime as recorded | replace the trial's rows |
| ``evaluations_<k>``, ``episodes_<k>`` file | size and mtime as recorded | replace checkpoint k's rows |

so a no-op ingest stats one directory per trial, and the driver's ingest after a checkpoint
(``trials=[id]``) reads that checkpoint's two files. Readers open the file read-only.

DuckDB lets no writer in while any reader holds the file open (a notebook, a report, the
dashboard's request), so the writer waits with backoff, and when the wait runs out raises
:class:`DatabaseBusy`, which callers treat as "later": the Parquet files stay the truth,
and the next ingestion catches up.
"""

from __future__ import annotations

import fcntl
import os
import time
from collections.abc import Collection
from contextlib import contextmanager
from pathlib import Path
from typing import NamedTuple

import duckdb
import pyarrow.parquet as pq

from pipelines import schema as S
from pipelines.errors import InputError
from pipelines.results import FALSIFICATION_FILE

DB_NAME = "sweep.duckdb"
WITH_METRICS = ("running", "completed", "stopped")  # trial states whose evaluations are loaded
SETTLE_NS = 2_000_000_000  # a trial directory unchanged this long is skipped by its mtime alone
# A trial's files whose rows are replaced whole when the file changes: (name, table, columns).
WHOLE_FILES = (
    ("trial.parquet", "trials", S.TRIALS),
    ("hyperparams.parquet", "hyperparams", S.HYPERPARAMS),
    (FALSIFICATION_FILE, "falsification", S.FALSIFICATION),
)
# Tables without a primary-key index: the episode rows (300 per evaluation) would spend most
# of an ingest and of the file on it; the per-checkpoint replace keeps them unique, which the
# tests check against a fresh ingest.
UNINDEXED = ("episodes",)


class DatabaseBusy(RuntimeError):
    """A reader held the database for the whole wait; ingest again later."""


class IngestSummary(NamedTuple):
    trials: int
    changed: int
    evaluations: int
    episodes: int


def db_path(out: Path) -> Path:
    return Path(out) / DB_NAME


@contextmanager
def _writer_lock(out: Path):
    out.mkdir(parents=True, exist_ok=True)
    with open(out / ".sweep.duckdb.lock", "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _create(con: duckdb.DuckDBPyConnection) -> None:
    con.execute("CREATE TABLE IF NOT EXISTS meta (key VARCHAR PRIMARY KEY, value VARCHAR)")
    for name, (columns, key) in S.TABLES.items():
        cols = ", ".join(f"{c} {t}" for c, t in columns.items())
        index = "" if name in UNINDEXED else f", PRIMARY KEY ({', '.join(key)})"
        con.execute(f"CREATE TABLE IF NOT EXISTS {name} ({cols}{index})")
    # what was loaded: a trial's directory mtime (NULL until it settles), and each file's
    con.execute("CREATE TABLE IF NOT EXISTS ingested (trial_id VARCHAR PRIMARY KEY, fingerprint VARCHAR)")
    con.execute(
        "CREATE TABLE IF NOT EXISTS ingested_files (trial_id VARCHAR, file VARCHAR, fingerprint VARCHAR, "
        "PRIMARY KEY (trial_id, file))"
    )
    rows = con.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchall()
    if not rows:
        con.execute("INSERT INTO meta VALUES ('schema_version', ?)", [str(S.SCHEMA_VERSION)])
    elif rows[0][0] != str(S.SCHEMA_VERSION):
        raise InputError(
            f"database: schema version {rows[0][0]}, this quadsweep writes version "
            f"{S.SCHEMA_VERSION}; re-ingest into a new out dir"
        )


def _connect_for_writing(path: Path, wait_s: float) -> duckdb.DuckDBPyConnection:
    # A short, fixed poll: readers that hold the file for seconds leave gaps of a fraction of
    # a second between their connections, and a backoff would sleep through them.
    deadline = time.monotonic() + wait_s
    while True:
        try:
            return duckdb.connect(str(path))
        except duckdb.IOException as exc:
            if "lock" not in str(exc).lower():
                raise
            if time.monotonic() > deadline:
                raise DatabaseBusy(f"{path}: held by a reader for {wait_s:.0f} s ({exc})") from None
            time.sleep(0.05)


def ingest(out: str | Path, wait_s: float = 60.0, trials: Collection[str] | None = None) -> IngestSummary:
    """Bring the database up to date with ``<out>/results`` (only the ``trials`` given: the
    driver's call after a checkpoint), waiting up to ``wait_s`` for readers to let go
    (:class:`DatabaseBusy` after that)."""
    out = Path(out)
    results = out / "results"
    if trials is None:
        ids = sorted(e.name for e in os.scandir(results) if e.is_dir()) if results.is_dir() else []
    else:
        ids = sorted(trials)
    changed = 0
    with _writer_lock(out):
        con = _connect_for_writing(db_path(out), wait_s)
        try:
            _create(con)
            known = dict(con.execute("SELECT trial_id, fingerprint FROM ingested").fetchall())
            now = time.time_ns()
            con.execute("BEGIN TRANSACTION")  # one for the whole ingest: all of it or none
            for trial_id in ids:
                d = results / trial_id
                try:
                    stamp = d.stat().st_mtime_ns
                except FileNotFoundError:
                    continue
                if known.get(trial_id) == str(stamp) or not (d / "trial.parquet").exists():
                    continue
                # A directory changed in the last seconds may change again within the file
                # system's timestamp granularity: it is compared file by file until it settles.
                fp = str(stamp) if now - stamp > SETTLE_NS else None
                changed += _update_trial(con, trial_id, d, fp, trial_id in known)
            con.execute("COMMIT")
            counts = [
                con.execute(f"SELECT count(*) FROM {t}").fetchall()[0][0]
                for t in ("trials", "evaluations", "episodes")
            ]
        finally:
            con.close()
    return IngestSummary(counts[0], changed, counts[1], counts[2])


def _select_list(columns: dict[str, str], files: list[Path]) -> str:
    """The table's columns; one that a later schema added (:data:`~pipelines.schema.
    ADDED_COLUMNS`) and that none of the files has reads as NULL. Only the newest file's
    schema is read (the latest checkpoint's: a resumed trial's later files come from the
    newer code): if it lacks a column, so do the older ones, and if it has it,
    ``union_by_name`` fills the older files' gaps."""
    newest = max(files, key=lambda f: (_step_of(f.name) or 0, f.name))
    present = set(pq.read_schema(newest).names)
    return ", ".join(
        c if c in present or c not in S.ADDED_COLUMNS else f"CAST(NULL AS {t}) AS {c}"
        for c, t in columns.items()
    )


def _files(d: Path) -> dict[str, str]:
    """A trial directory's Parquet files (not the temporary ones), each with a fingerprint."""
    out = {}
    for e in os.scandir(d):
        if e.name.endswith(".parquet") and not e.name.startswith("."):
            st = e.stat()
            out[e.name] = f"{st.st_size}:{st.st_mtime_ns}"
    return out


def _step_of(name: str) -> int | None:
    """The checkpoint of an ``evaluations_<step>`` or ``episodes_<step>`` file; None otherwise."""
    kind, _, step = name.removesuffix(".parquet").partition("_")
    return int(step) if kind in ("evaluations", "episodes") and step.isdigit() else None


def _update_trial(con, trial_id: str, d: Path, fp: str | None, known: bool) -> int:
    """Bring one trial's rows up to date (inside the ingest's transaction), reading only its
    changed files; 1 if anything changed. The trial, hyperparameter and falsification rows
    are replaced whole (a small file each), the metric rows checkpoint by checkpoint; a trial
    that is not running, completed or stopped (a failed one) keeps no metric rows."""
    files = _files(d)
    stored = dict(
        con.execute("SELECT file, fingerprint FROM ingested_files WHERE trial_id = ?", [trial_id]).fetchall()
    )
    changed = {n for n in files.keys() | stored.keys() if files.get(n) != stored.get(n)}
    if not changed:
        con.execute("INSERT OR REPLACE INTO ingested VALUES (?, ?)", [trial_id, fp])
        return 0
    for name, table, columns in WHOLE_FILES:
        if name in changed:
            con.execute(f"DELETE FROM {table} WHERE trial_id = ?", [trial_id])
            if name in files:
                con.execute(
                    f"INSERT INTO {table} SELECT {', '.join(columns)} FROM read_parquet(?)",
                    [str(d / name)],
                )
    status = con.execute("SELECT status FROM trials WHERE trial_id = ?", [trial_id]).fetchall()
    with_metrics = bool(status) and status[0][0] in WITH_METRICS
    metric = {n for n in files if _step_of(n) is not None} if with_metrics else set()
    loaded = {n for n in stored if _step_of(n) is not None}
    # checkpoints to reload: a file new, changed or gone, or loaded and no longer wanted (all
    # of them once a trial fails), or wanted and not loaded (all of them after a failure)
    stale = {_step_of(n) for n in (changed | (metric ^ loaded)) if _step_of(n) is not None}
    if stale and known:
        marks = ", ".join("?" * len(stale))
        for table in ("episodes", "evaluations"):
            con.execute(
                f"DELETE FROM {table} WHERE trial_id = ? AND checkpoint_step IN ({marks})",
                [trial_id, *sorted(stale)],
            )
    for table, columns in (("evaluations", S.EVALUATIONS), ("episodes", S.EPISODES)):
        paths = [d / n for n in sorted(metric) if n.startswith(table + "_") and _step_of(n) in stale]
        if paths:
            con.execute(
                f"INSERT INTO {table} SELECT {_select_list(columns, paths)} "
                "FROM read_parquet(?, union_by_name = true)",
                [[str(p) for p in paths]],
            )
    kept = {n: f for n, f in files.items() if _step_of(n) is None or n in metric}
    con.execute("DELETE FROM ingested_files WHERE trial_id = ?", [trial_id])
    if kept:  # one statement: DuckDB's executemany runs one per row
        rows = ", ".join(["(?, ?, ?)"] * len(kept))
        con.execute(
            f"INSERT INTO ingested_files VALUES {rows}",
            [v for n, f in kept.items() for v in (trial_id, n, f)],
        )
    con.execute("INSERT OR REPLACE INTO ingested VALUES (?, ?)", [trial_id, fp])
    return 1


def open_readonly(out: str | Path, retries: int = 20) -> duckdb.DuckDBPyConnection:
    """A read-only connection, checking the schema version; waits out a writer briefly."""
    path = db_path(Path(out))
    if not path.exists():
        raise InputError(f"{out}: no experiment database ({DB_NAME}); run a sweep or `sweep ingest` first")
    for attempt in range(retries):
        try:
            con = duckdb.connect(str(path), read_only=True)
            break
        except duckdb.IOException:
            if attempt == retries - 1:
                raise
            time.sleep(0.25)
    rows = con.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchall()
    if not rows or rows[0][0] != str(S.SCHEMA_VERSION):
        found = rows[0][0] if rows else "none"
        con.close()
        raise InputError(f"{path}: schema version {found}, expected {S.SCHEMA_VERSION}")
    return con


def read_rows(out: str | Path, sql: str) -> list[dict]:
    """The rows of one read-only query on a sweep's database, as dicts by column name."""
    con = open_readonly(out)
    try:
        rel = con.execute(sql)
        names = [d[0] for d in rel.description]
        return [dict(zip(names, r, strict=True)) for r in rel.fetchall()]
    finally:
        con.close()
