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
| ``evaluations``, ``episodes`` (compacted) | size and mtime as recorded | replace its metric rows |

so a no-op ingest stats one directory per trial, the driver's ingest after a checkpoint
(``trials=[id]``) reads that checkpoint's two files, and an ended trial costs two file reads
(quadsweep.store.results: a step's rows come from the compacted file when it holds the step, else
from the step's own file). Readers open the file read-only.

DuckDB lets no writer in while any reader holds the file open (a notebook, a report, the
dashboard's request), so the writer waits with backoff, and when the wait runs out raises
:class:`DatabaseBusy`, which callers treat as "later": the Parquet files stay the truth,
and the next ingestion catches up.
"""

from __future__ import annotations

import os
import time
from collections.abc import Collection
from pathlib import Path
from typing import NamedTuple

import duckdb
import pyarrow as pa

from quadsweep.errors import InputError
from quadsweep.store import results as R
from quadsweep.store import schema as S
from quadsweep.store.atomic import exclusive_lock, no_space_is
from quadsweep.store.outdir import DATABASE as DB_NAME
from quadsweep.store.outdir import METRIC_KINDS, OutDir, is_metric_file, step_of
from quadsweep.store.results import FALSIFICATION_FILE

WITH_METRICS = ("running", "completed", "stopped")  # trial states whose evaluations are loaded
SETTLE_NS = 2_000_000_000  # a trial directory's mtime is recorded as its mark once unchanged this long
# A trial's files whose rows are replaced whole when the file changes: (name, table).
WHOLE_FILES = (
    ("trial.parquet", "trials"),
    ("hyperparams.parquet", "hyperparams"),
    (FALSIFICATION_FILE, "falsification"),
)
# Tables without a primary-key index: the episode rows (300 per evaluation) would spend most
# of an ingest and of the file on it; the per-checkpoint replace keeps them unique, which the
# tests check against a fresh ingest.
UNINDEXED = ("episodes",)
COMPACTED = {f"{kind}.parquet" for kind in METRIC_KINDS}  # an ended trial's (quadsweep.store.results)


class DatabaseBusy(RuntimeError):
    """A reader held the database for the whole wait; ingest again later."""


class IngestSummary(NamedTuple):
    trials: int
    changed: int
    evaluations: int
    episodes: int
    damaged: tuple = ()  # the files it could not read (store.results.Damage), left out


def db_path(out: Path | OutDir) -> Path:
    return OutDir(out).database


def _writer_lock(out: Path):
    return exclusive_lock(OutDir(out).database_lock)


class BookkeepingTable(NamedTuple):
    """A table of the database's own, beside the results' (``schema.TABLES``)."""

    doc: str
    columns: dict[str, tuple[str, str]]  # name -> (type, meaning)
    key: tuple[str, ...]


BOOKKEEPING = {
    "meta": BookkeepingTable(
        "The database's own facts.",
        {"key": ("VARCHAR", "`schema_version`"), "value": ("VARCHAR", "Its value.")},
        ("key",),
    ),
    "ingested": BookkeepingTable(
        "What the last ingest saw of each trial.",
        {
            "trial_id": ("VARCHAR", "The trial."),
            "fingerprint": ("VARCHAR", "Its result directory's mtime once settled, else NULL."),
        },
        ("trial_id",),
    ),
    "ingested_files": BookkeepingTable(
        "What the last ingest loaded of each result file: a file whose size or mtime differs is "
        "loaded again.",
        {
            "trial_id": ("VARCHAR", "The trial."),
            "file": ("VARCHAR", "The file's name in `results/<trial_id>/`."),
            "fingerprint": ("VARCHAR", "Its size and mtime, `size:mtime_ns`."),
        },
        ("trial_id", "file"),
    ),
}


def _create(con: duckdb.DuckDBPyConnection) -> None:
    tables = {n: ({c: t for c, (t, _) in b.columns.items()}, b.key) for n, b in BOOKKEEPING.items()}
    for name, (columns, key) in {**tables, **S.TABLES}.items():
        cols = ", ".join(f"{c} {t}" for c, t in columns.items())
        index = "" if name in UNINDEXED else f", PRIMARY KEY ({', '.join(key)})"
        con.execute(f"CREATE TABLE IF NOT EXISTS {name} ({cols}{index})")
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
    out = OutDir(out)
    ids = sorted(trials) if trials is not None else out.trial_ids()
    with no_space_is(db_path(out), None, "the experiment database"), _writer_lock(out):
        con = _connect_for_writing(db_path(out), wait_s)
        try:
            return _ingest_into(con, out, ids)
        finally:
            con.close()


def _ingest_into(con, out: OutDir, ids: list[str]) -> IngestSummary:
    """Bring ``con``'s database up to date with the trials ``ids``, in one transaction (all of
    it or none), and count its rows."""
    con.execute("SET enable_progress_bar = false")  # a long load would draw over the live display
    _create(con)
    con.execute("BEGIN TRANSACTION")
    work = _Ingest(con, out, ids)
    changed = work.run()
    con.execute("COMMIT")
    counts = [
        con.execute(f"SELECT count(*) FROM {t}").fetchall()[0][0]
        for t in ("trials", "evaluations", "episodes")
    ]
    return IngestSummary(counts[0], changed, counts[1], counts[2], tuple(work.damaged))


def rebuild(out: str | Path) -> IngestSummary:
    """A new database from every trial's files, written to a temporary name and renamed over
    the old one. The file an incremental ingest grows keeps the space of its many small
    appends and replaced rows (a real sweep's: 39 MB against 20 MB rebuilt); readers that
    hold the old file keep reading it, and none blocks the rebuild."""
    out = OutDir(out)
    path = db_path(out)
    tmp = path.with_name(f".{path.name}.rebuild")
    with no_space_is(path, None, "the rebuilt experiment database"), _writer_lock(out):
        for stale in (tmp, tmp.with_name(tmp.name + ".wal")):
            stale.unlink(missing_ok=True)
        con = duckdb.connect(str(tmp))
        try:
            summary = _ingest_into(con, out, out.trial_ids())
        finally:
            con.close()  # checkpoints: no write-ahead log is left beside the new file
        # A log a crashed writer left belongs to the old file; DuckDB would replay it into
        # the new one. No writer is live: this process holds the writer's lock.
        path.with_name(path.name + ".wal").unlink(missing_ok=True)
        os.replace(tmp, path)
    return summary


def _files(d: Path) -> dict[str, str]:
    """A trial directory's Parquet files (not the temporary ones), each with a fingerprint."""
    out = {}
    for e in os.scandir(d):
        if e.name.endswith(".parquet") and not e.name.startswith("."):
            st = e.stat()
            out[e.name] = f"{st.st_size}:{st.st_mtime_ns}"
    return out


class _Change(NamedTuple):
    trial_id: str
    d: Path
    fp: str | None  # the directory's mtime once settled, else None
    known: bool  # ingested before
    files: dict[str, str]  # name -> fingerprint, on disk now
    stored: dict[str, str]  # the same, as last ingested
    changed: set[str]  # names whose fingerprint differs (new, changed or gone)


class _Ingest:
    """One ingest's work, gathered trial by trial and then run as a few statements per
    table: DuckDB reads a list of files in parallel, and a statement per trial (or per
    file) costs more than its rows (a study's full ingest is 640 files of 5.76M rows).

    | phase | per trial, no statement | then, per table |
    |---|---|---|
    | 1 | compare files with stored fingerprints; queue whole files | delete replaced rows; load trials |
    | 2 | with its status: metric rows to delete, files to load | delete; load the queue; fingerprints |
    """

    def __init__(self, con, out: OutDir, ids: list[str]):
        self.con, self.out, self.ids = con, out, ids
        self.delete_trials: dict[str, set[str]] = {t: set() for t in S.TABLES}
        self.delete_steps: dict[str, list[tuple[str, int]]] = {t: [] for t in METRIC_KINDS}
        self.load: dict[str, list[Path]] = {t: [] for t in S.TABLES}
        self.fingerprints: list[tuple[str, str, str]] = []
        self.ingested: list[tuple[str, str | None]] = []
        self.damaged: list[R.Damage] = []

    def run(self) -> int:
        changes = self._compare()
        self._delete()
        self._load(("trials",))
        rows = self.con.execute(
            "SELECT trial_id, status FROM trials WHERE trial_id IN (SELECT unnest(?))",
            [[c.trial_id for c in changes]],
        ).fetchall()
        status = dict(rows)
        for c in changes:
            self._metrics(c, status.get(c.trial_id) in WITH_METRICS)
        self._delete()
        self._load([t for t in S.TABLES if t != "trials"])
        self._record([c.trial_id for c in changes])
        return len(changes)

    def _compare(self) -> list[_Change]:
        con = self.con
        known = dict(con.execute("SELECT trial_id, fingerprint FROM ingested").fetchall())
        now = time.time_ns()
        candidates = []
        for trial_id in self.ids:
            d = self.out.result_dir(trial_id)
            try:
                stamp = d.stat().st_mtime_ns
            except FileNotFoundError:
                continue
            # Every trial is compared file by file: a file damaged in place (truncated,
            # overwritten) leaves its directory's mtime as it was.
            if not self.out.trial_row(trial_id).exists():
                continue
            # A directory changed in the last seconds may change again within the file
            # system's timestamp granularity: it is compared file by file until it settles.
            candidates.append((trial_id, d, str(stamp) if now - stamp > SETTLE_NS else None))
        stored: dict[str, dict[str, str]] = {}
        rows = con.execute(
            "SELECT trial_id, file, fingerprint FROM ingested_files WHERE trial_id IN (SELECT unnest(?))",
            [[t for t, _, _ in candidates]],
        ).fetchall()
        for trial_id, name, fp in rows:
            stored.setdefault(trial_id, {})[name] = fp
        changes = []
        for trial_id, d, fp in candidates:
            files, before = _files(d), stored.get(trial_id, {})
            changed = {n for n in files.keys() | before.keys() if files.get(n) != before.get(n)}
            # A damaged file is as good as gone: named, its rows (if any) dropped, compared
            # again at the next ingest; the trial's other files and every other trial load.
            for name in sorted(n for n in changed if n in files):
                if (reason := R.damage(d / name)) is not None:
                    self.damaged.append(R.Damage(trial_id, d / name, reason))
                    del files[name]
                    fp = None
            changed = {n for n in files.keys() | before.keys() if files.get(n) != before.get(n)}
            if not changed:
                self.ingested.append((trial_id, fp))
                continue
            c = _Change(trial_id, d, fp, trial_id in known, files, before, changed)
            for name, table in WHOLE_FILES:
                if name in changed:
                    if c.known:
                        self.delete_trials[table].add(trial_id)
                    if name in files:
                        self.load[table].append(d / name)
            changes.append(c)
        return changes

    def _metrics(self, c: _Change, with_metrics: bool) -> None:
        """Trial ``c``'s metric rows: the trial's, hyperparameter and falsification rows are
        replaced whole (a small file each), the metric rows checkpoint by checkpoint, or all
        of them when a compacted file came, changed or went; a trial that is not running,
        completed or stopped (a failed one) keeps none."""
        metric = {n for n in c.files if is_metric_file(n)} if with_metrics else set()
        loaded = {n for n in c.stored if is_metric_file(n)}
        moved = c.changed | (metric ^ loaded)  # metric files new, changed, gone, or (un)wanted
        if moved & COMPACTED:  # reload what a reader reads now (quadsweep.store.results)
            for table in METRIC_KINDS:
                if c.known:
                    self.delete_trials[table].add(c.trial_id)
                if with_metrics:
                    self.load[table] += R.metric_sources(self.out, c.trial_id, table)
        else:  # a step a compacted file holds keeps the rows read from it
            stale = {step_of(n) for n in moved if step_of(n) is not None}
            for table in METRIC_KINDS:
                held = set()
                if stale and metric & COMPACTED:
                    held = R.compacted_steps(self.out, c.trial_id, table)
                steps = stale - held
                if c.known:
                    self.delete_steps[table] += [(c.trial_id, step) for step in sorted(steps)]
                self.load[table] += [
                    c.d / n for n in sorted(metric) if n.startswith(table + "_") and step_of(n) in steps
                ]
        kept = {n: f for n, f in c.files.items() if not is_metric_file(n) or n in metric}
        self.fingerprints += [(c.trial_id, n, f) for n, f in kept.items()]
        self.ingested.append((c.trial_id, c.fp))

    def _delete(self) -> None:
        for table, ids in self.delete_trials.items():
            if ids:
                self.con.execute(f"DELETE FROM {table} WHERE trial_id IN (SELECT unnest(?))", [sorted(ids)])
                ids.clear()
        for table, pairs in self.delete_steps.items():
            if pairs:
                steps = pa.table(
                    {"trial_id": [p[0] for p in pairs], "checkpoint_step": [p[1] for p in pairs]}
                )
                self.con.register("stale_steps", steps)
                self.con.execute(
                    f"DELETE FROM {table} USING stale_steps s WHERE {table}.trial_id = s.trial_id "
                    f"AND {table}.checkpoint_step = s.checkpoint_step"
                )
                self.con.unregister("stale_steps")
                pairs.clear()

    def _load(self, tables) -> None:
        """Each table's queued files, by column name: a column a later schema added
        (:data:`~quadsweep.store.schema.ADDED_COLUMNS`) reads as NULL from the files that lack it."""
        for table in tables:
            paths = self.load[table]
            if paths:
                # No hive partitioning: DuckDB would read an out dir under ``.../seed=0/`` as a
                # partition and add a ``seed`` column to every row.
                self.con.execute(
                    f"INSERT INTO {table} BY NAME SELECT * FROM "
                    "read_parquet(?, union_by_name = true, hive_partitioning = false)",
                    [[str(p) for p in paths]],
                )
                paths.clear()

    def _record(self, replaced: list[str]) -> None:
        """What was loaded: every changed trial's file fingerprints, every trial's mark."""
        con = self.con
        if replaced:
            con.execute("DELETE FROM ingested_files WHERE trial_id IN (SELECT unnest(?))", [replaced])
        for name, rows, columns in (
            ("ingested_files", self.fingerprints, ("trial_id", "file", "fingerprint")),
            ("ingested", self.ingested, ("trial_id", "fingerprint")),
        ):
            if rows:
                table = pa.table({c: [r[i] for r in rows] for i, c in enumerate(columns)})
                con.register("new_rows", table)
                con.execute(f"INSERT OR REPLACE INTO {name} SELECT * FROM new_rows")
                con.unregister("new_rows")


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
