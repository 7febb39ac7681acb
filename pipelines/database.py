"""The experiment database: one writer builds ``<out>/sweep.duckdb`` from the Parquet files.

Ingestion takes an exclusive lock (one writer, even across processes), replaces each
changed trial's rows inside one transaction (idempotent: ingesting again never duplicates
a row), and loads metric rows only for completed trials. Readers open the file read-only.
"""

from __future__ import annotations

import fcntl
import hashlib
import time
from contextlib import contextmanager
from pathlib import Path
from typing import NamedTuple

import duckdb

from pipelines import schema as S
from pipelines.errors import InputError
from pipelines.results import checkpoint_files

DB_NAME = "sweep.duckdb"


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


def ingest(out: str | Path) -> IngestSummary:
    """Bring the database up to date with ``<out>/results``."""
    out = Path(out)
    trial_files = sorted((out / "results").glob("*/trial.parquet"))
    changed = 0
    with _writer_lock(out):
        con = duckdb.connect(str(db_path(out)))
        try:
            _create(con)
            known = dict(con.execute("SELECT trial_id, fingerprint FROM ingested").fetchall())
            for trial_file in trial_files:
                trial_id = trial_file.parent.name
                metric_files = checkpoint_files(out, trial_id)
                fp = _fingerprint([trial_file, *metric_files])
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


def _replace_trial(con, trial_id: str, trial_file: Path, metric_files: list[Path], fp: str) -> None:
    con.execute("BEGIN TRANSACTION")
    try:
        for table in ("episodes", "evaluations", "trials"):
            con.execute(f"DELETE FROM {table} WHERE trial_id = ?", [trial_id])
        con.execute(
            f"INSERT INTO trials SELECT {', '.join(S.TRIALS)} FROM read_parquet(?)", [str(trial_file)]
        )
        status = con.execute("SELECT status FROM trials WHERE trial_id = ?", [trial_id]).fetchall()[0][0]
        if status == "completed":
            for table, columns in (("evaluations", S.EVALUATIONS), ("episodes", S.EPISODES)):
                files = [str(f) for f in metric_files if f.name.startswith(table)]
                if files:
                    con.execute(
                        f"INSERT INTO {table} SELECT {', '.join(columns)} FROM read_parquet(?)", [files]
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
