"""Out dirs built from records (:mod:`quadsweep.store.record`): ``sweep merge``, and a folder
of records read as one out dir by ``sweep report``, ``sql``, ``dashboard`` and ``status``.

Merging checks every record whole and every trial against what the out dir and the other
records already hold before it writes a file: a damaged record, or a trial whose rows
differ, is refused in one line and the out dir stays as it was. A trial merged twice writes
nothing the second time. Each file goes in atomically, a trial's row last, so a merge cut
short leaves trials that are whole or absent.
"""

from __future__ import annotations

import hashlib
import io
import os
import shutil
import zipfile
from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext
from pathlib import Path
from typing import NamedTuple

import pyarrow as pa
import pyarrow.parquet as pq

from quadsweep.errors import InputError
from quadsweep.store.atomic import write_bytes, write_parquet
from quadsweep.store.outdir import OutDir, user_cache
from quadsweep.store.record import (
    ROW_KINDS,
    SUFFIX,
    TEST_FILE,
    TIMINGS,
    TrialRows,
    read_record,
    rows_digest,
    trial_tables,
)


class MergeSummary(NamedTuple):
    records: int
    trials: int  # in the records
    new_trials: int  # not in the out dir before
    files_written: int


def _table_digests(tables: dict[str, pa.Table]) -> dict[str, str]:
    return {k: rows_digest(t) for k, t in tables.items()}


def _actor_entry(raw: bytes) -> bytes | None:
    """The actor a checkpoint zip carries (``actor.npz``'s bytes), None if it has none."""
    try:
        with zipfile.ZipFile(io.BytesIO(raw)) as z:
            return z.read("actor.npz") if "actor.npz" in z.namelist() else None
    except (zipfile.BadZipFile, OSError):
        return None


def _same_test(a: pa.Table, b: pa.Table) -> bool:
    """Whether two one-row test evaluations hold the same numbers (NaN equal to NaN)."""

    def values(t: pa.Table) -> dict:
        row = t.to_pylist()[0]
        return {
            k: "nan" if isinstance(v, float) and v != v else v for k, v in row.items() if k not in TIMINGS
        }

    return values(a) == values(b)


def merge(
    records: list[str | Path], out: str | Path, hold: Callable[[Path], AbstractContextManager] | None = None
) -> MergeSummary:
    """Build or extend the out dir ``out`` from ``records``: every record and trial is checked
    before a file is written (module docstring); ``hold(out)`` is held while writing (the
    CLI's: the out dir's ownership, so that no sweep runs on it meanwhile). The database is
    brought up to date after."""
    from quadsweep.store.database import ingest

    if not records:
        raise InputError("RECORD: give at least one record (a *.record.zip file)")
    od = OutDir(out)
    if od.root.exists() and not od.root.is_dir():
        raise InputError(f"--out: {out} is a file, not an out dir")
    incoming: dict[str, TrialRows] = {}
    for path in records:
        for trial in read_record(path):
            if (seen := incoming.get(trial.trial_id)) is not None:
                _check_same(seen, trial, f"records {seen.source} and {trial.source}")
            else:
                incoming[trial.trial_id] = trial
    for trial in incoming.values():  # refuses before anything is written, the out dir included
        _plan(od, trial)
    with hold(od.root) if hold is not None else nullcontext():
        new = sum(not od.trial_row(t).exists() for t in incoming)
        plans = [_plan(od, trial) for trial in incoming.values()]  # again: now that it is held
        written = 0
        for files in plans:
            for path, payload in files:
                if isinstance(payload, pa.Table):
                    write_parquet(payload, path)
                else:
                    write_bytes(path, payload)
                written += 1
        if written or not od.database.exists():
            ingest(od)
    return MergeSummary(len(records), len(incoming), new, written)


def _check_same(a: TrialRows, b: TrialRows, where: str) -> None:
    """Refuse a trial whose rows differ between two holders (a record, or the out dir)."""
    da, db = _table_digests(a.tables), _table_digests(b.tables)
    differ = [k for k in ROW_KINDS if da[k] != db[k]]
    if not differ and a.spec != b.spec:
        differ = ["spec"]
    for name in set(a.tests) & set(b.tests):
        if not _same_test(a.tests[name], b.tests[name]):
            differ.append(f"test evaluation {name}")
    for step in set(a.checkpoints) & set(b.checkpoints):
        if _actor_entry(a.checkpoints[step]) != _actor_entry(b.checkpoints[step]):
            differ.append(f"checkpoint step {step}")
    if differ:
        raise InputError(
            f"trial {a.trial_id}: its {differ[0]} rows differ between {where}; refused, nothing merged"
        )


def _plan(od: OutDir, trial: TrialRows) -> list[tuple[Path, pa.Table | bytes]]:
    """The files to write for ``trial`` (none it already has), the trial's row last; refuses
    a trial whose rows in the out dir differ from the record's."""
    tid = trial.trial_id
    have_row = od.trial_row(tid).exists() or od.result_dir(tid).is_dir()
    if have_row:
        tests = {p.name: pq.read_table(p) for p in _test_paths(od, tid)}
        ckpts = {s: p.read_bytes() for s, p in od.checkpoint_steps(tid).items() if s in trial.checkpoints}
        spec = od.spec_file(tid).read_bytes() if od.spec_file(tid).exists() else trial.spec
        held = TrialRows(tid, trial_tables(od, tid), spec, tests, ckpts, str(od.root))
        _check_same(trial, held, f"{trial.source} and the out dir {od.root}")
    files: list[tuple[Path, pa.Table | bytes]] = []
    if not od.spec_file(tid).exists():
        files.append((od.spec_file(tid), trial.spec))
    for step, raw in sorted(trial.checkpoints.items()):
        if not od.checkpoint(tid, step).exists():
            files.append((od.checkpoint(tid, step), raw))
    test_dir = od.test_evaluation(tid, 0, "x", None, 0).parent
    for name, row in sorted(trial.tests.items()):
        if not (test_dir / name).exists():
            files.append((test_dir / name, row))
    if not have_row:
        t = trial.tables
        files.append((od.hyperparams(tid), t["hyperparams"]))
        files.append((od.metric_file(tid, "evaluations"), t["evaluations"]))
        if t["falsification"].num_rows:
            files.append((od.falsification(tid), t["falsification"]))
        files.append((od.trial_row(tid), t["trials"]))
    return files


def _test_paths(od: OutDir, trial_id: str) -> list[Path]:
    d = od.test_evaluation(trial_id, 0, "x", None, 0).parent
    return sorted(d / n for n in os.listdir(d) if TEST_FILE.match(n)) if d.is_dir() else []


# --- a folder of records, read as one out dir ---------------------------------------------------


def records_in(folder: str | Path) -> list[Path]:
    """The records a folder holds, sorted by name."""
    folder = Path(folder)
    return sorted(p for p in folder.iterdir() if p.name.endswith(SUFFIX)) if folder.is_dir() else []


def cache_root() -> Path:
    """Where the out dirs merged from folders of records are kept."""
    return user_cache() / "records"


def readable_out(path: str | Path) -> Path:
    """``path`` itself for a sweep's out dir; for a folder of records and no database, the
    out dir merged from them (once per set of records: kept in :func:`cache_root`)."""
    path = Path(path)
    found = records_in(path)
    if not found or OutDir(path).database.exists() or OutDir(path).results.is_dir():
        return path
    digest = hashlib.sha256()
    for record in found:
        digest.update(record.name.encode() + b"\0" + hashlib.sha256(record.read_bytes()).digest())
    target = cache_root() / digest.hexdigest()[:16]
    if (target / ".merged").exists():
        return target
    tmp = target.with_name(f"{target.name}.{os.getpid()}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        merge(found, tmp)
        (tmp / ".merged").write_text("\n".join(r.name for r in found) + "\n")
        try:
            os.replace(tmp, target)
        except OSError:  # another process merged the same records first: theirs is the same
            if not (target / ".merged").exists():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return target
