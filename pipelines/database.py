"""The experiment database: one writer builds ``<out>/sweep.duckdb`` from the Parquet files.

Ingestion takes an exclusive lock (one writer, even across processes), replaces each
changed trial's rows inside one transaction (idempotent: ingesting again never duplicates
a row), and loads the metric rows of running and completed trials (a running trial's
checkpoints are live; a failed trial has none). Readers open the file read-only.

DuckDB lets no writer in while any reader holds the file open (a notebook, a report, the
dashboard's request), so the writer waits with backoff, and when the wait runs out raises
:class:`DatabaseBusy`, which callers treat as "later": the Parquet files stay the truth,
and the next ingestion catches up.
"""

from __future__ import annotations

import fcntl
import hashlib
import time
from contextlib import contextmanager
from pathlib import Path
from typing import NamedTuple

import duckdb
import pyarrow.parquet as pq

from pipelines import schema as S
from pipelines.errors import InputError
from pipelines.results import FALSIFICATION_FILE, checkpoint_files

DB_NAME = "sweep.duckdb"
WITH_METRICS = ("running", "completed", "stopped")  # trial states whose evaluations are loaded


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
        con.execute(f"CREATE TABLE IF NOT EXISTS {name} ({cols}, PRIMARY KEY ({', '.join(key)}))")
    con.execute("CREATE TABLE IF NOT EXISTS ingested (trial_id VARCHAR PRIMARY KEY, fingerprint VARCHAR)")
    rows = con.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchall()
    if not rows:
        con.execute("INSERT INTO meta VALUES ('schema_version', ?)", [str(S.SCHEMA_VERSION)])
    elif rows[0][0] != str(S.SCHEMA_VERSION):
        raise InputError(
            f"database: schema version {rows[0][0]}, this quadsweep writes version "
            f"{S.SCHEMA_VERSION}; re-ingest into a new out dir"
        )


def _fingerprint(files: list[Path]) -> str:
    h = hashlib.sha256()
    for f in files:
        st = f.stat()
        h.update(f"{f.name}:{st.st_size}:{st.st_mtime_ns}\n".encode())
    return h.hexdigest()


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


def ingest(out: str | Path, wait_s: float = 60.0) -> IngestSummary:
    """Bring the database up to date with ``<out>/results``, waiting up to ``wait_s`` for
    readers to let go (:class:`DatabaseBusy` after that)."""
    out = Path(out)
    trial_files = sorted((out / "results").glob("*/trial.parquet"))
    changed = 0
    with _writer_lock(out):
        con = _connect_for_writing(db_path(out), wait_s)
        try:
            _create(con)
            known = dict(con.execute("SELECT trial_id, fingerprint FROM ingested").fetchall())
            for trial_file in trial_files:
                trial_id = trial_file.parent.name
                metric_files = checkpoint_files(out, trial_id)
                extra = [
                    p
                    for p in (
                        trial_file.with_name("hyperparams.parquet"),
                        trial_file.with_name(FALSIFICATION_FILE),
                    )
                    if p.exists()
                ]
                fp = _fingerprint([trial_file, *extra, *metric_files])
                if known.get(trial_id) == fp:
                    continue
                _replace_trial(con, trial_id, trial_file, metric_files, fp)
                changed += 1
            counts = [
                con.execute(f"SELECT count(*) FROM {t}").fetchall()[0][0]
                for t in ("trials", "evaluations", "episodes")
            ]
        finally:
            con.close()
    return IngestSummary(counts[0], changed, counts[1], counts[2])


def _select_list(columns: dict[str, str], files: list[Path]) -> str:
    """The table's columns; one that a later schema added (:data:`~pipelines.schema.
    ADDED_COLUMNS`) and that none of the files has reads as NULL."""
    present = set()
    for f in files:
        present.update(pq.read_schema(f).names)
    return ", ".join(
        c if c in present or c not in S.ADDED_COLUMNS else f"CAST(NULL AS {t}) AS {c}"
        for c, t in columns.items()
    )


def _replace_trial(con, trial_id: str, trial_file: Path, metric_files: list[Path], fp: str) -> None:
    con.execute("BEGIN TRANSACTION")
    try:
        for table in ("falsification", "episodes", "evaluations", "hyperparams", "trials"):
            con.execute(f"DELETE FROM {table} WHERE trial_id = ?", [trial_id])
        con.execute(
            f"INSERT INTO trials SELECT {', '.join(S.TRIALS)} FROM read_parquet(?)", [str(trial_file)]
        )
        hyper_file = trial_file.with_name("hyperparams.parquet")
        if hyper_file.exists():
            con.execute(
                f"INSERT INTO hyperparams SELECT {', '.join(S.HYPERPARAMS)} FROM read_parquet(?)",
                [str(hyper_file)],
            )
        status = con.execute("SELECT status FROM trials WHERE trial_id = ?", [trial_id]).fetchall()[0][0]
        if status in WITH_METRICS:
            for table, columns in (("evaluations", S.EVALUATIONS), ("episodes", S.EPISODES)):
                files = [f for f in metric_files if f.name.startswith(table)]
                if files:
                    con.execute(
                        f"INSERT INTO {table} SELECT {_select_list(columns, files)} "
                        "FROM read_parquet(?, union_by_name = true)",
                        [[str(f) for f in files]],
                    )
            falsified = trial_file.with_name(FALSIFICATION_FILE)
            if falsified.exists():
                con.execute(
                    f"INSERT INTO falsification SELECT {', '.join(S.FALSIFICATION)} FROM read_parquet(?)",
                    [str(falsified)],
                )
        con.execute("INSERT OR REPLACE INTO ingested VALUES (?, ?)", [trial_id, fp])
        con.execute("COMMIT")
    except Exception:
        con.execute("ROLLBACK")
        raise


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
