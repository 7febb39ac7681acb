"""A sweep's portable record: one zip file that holds what the database and the report need
of every ended trial, and the merge that builds (or extends) an out dir from records.

A study outlives a sitting, a machine and a disk; its record is what can be committed,
copied or mailed. It holds rows, JSON and the checkpoints' actors, never a pickle and never
a path of the machine that wrote it:

```text
record.json                                the manifest: format, trials, rows, every member's sha256
tables/trials.parquet                      each ended trial's row (completed, or stopped early)
tables/hyperparams.parquet                 their hyperparameters
tables/evaluations.parquet                 every checkpoint's evaluation on the validation queries
tables/falsification.parquet               their falsifications, where any ran
tables/test_evaluations.parquet            the test-query evaluations a report made (heldout)
specs/<trial_id>.json                      each trial's spec.json
checkpoints/<trial_id>/step_<step>.zip     the checkpoints a report can select (the actor alone)
```

Per-episode rows travel in no record: no table reads them, and they are most of a sweep's
bytes. A merged trial therefore has no ``episodes.parquet``; everything else of it is what
its sweep wrote, and ``sweep run`` on the merged out dir finds it ended and trains nothing.

Merging checks every record whole (each member against its sha256) and every trial against
what the out dir and the other records already hold before it writes a file: a damaged
record, or a trial whose rows differ, is refused in one line and the out dir stays as it
was. A trial merged twice writes nothing the second time. Each file goes in atomically, a
trial's row last, so a merge cut short leaves trials that are whole or absent.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
import shutil
import zipfile
from collections.abc import Callable, Mapping
from contextlib import AbstractContextManager, nullcontext
from pathlib import Path, PurePosixPath
from typing import NamedTuple

import pyarrow as pa
import pyarrow.parquet as pq

from quadsweep.errors import InputError
from quadsweep.store import results as R
from quadsweep.store import schema as S
from quadsweep.store.atomic import write_bytes, write_parquet
from quadsweep.store.outdir import OutDir, user_cache

FORMAT = 1
SUFFIX = ".record.zip"
MANIFEST = "record.json"
ENDED = ("completed", "stopped")
# The kinds of row a record carries, by their table in the record and the database.
ROW_KINDS = ("trials", "hyperparams", "evaluations", "falsification")
TEST_KEY = ("trial_id", "checkpoint_step", "test_condition", "test_severity", "test_seed")
TIMINGS = ("simulate_s", "stl_s")  # how long an evaluation took: not one of its figures
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)  # every member's stamp: the same sweep gives the same bytes
_TEST_FILE = re.compile(r"^step_(\d+)_(.+)_([^_]+)_seed(-?\d+)\.parquet$")
_MEMBER = re.compile(
    r"^(record\.json|tables/(trials|hyperparams|evaluations|falsification|test_evaluations)\.parquet"
    r"|specs/[0-9a-f]{12}\.json|checkpoints/[0-9a-f]{12}/step_\d+\.zip)$"
)
_CHECKPOINT_MEMBER = re.compile(r"^checkpoints/([0-9a-f]{12})/step_(\d+)\.zip$")


class RecordSummary(NamedTuple):
    path: Path
    trials: int
    left_out: dict[str, int]  # trials not ended, by state: a record holds ended trials only
    checkpoints: int
    test_evaluations: int
    bytes: int


class MergeSummary(NamedTuple):
    records: int
    trials: int  # in the records
    new_trials: int  # not in the out dir before
    files_written: int


class TrialRows(NamedTuple):
    """One trial as a record holds it."""

    trial_id: str
    tables: dict[str, pa.Table]  # ROW_KINDS (falsification may be empty)
    spec: bytes
    tests: dict[str, pa.Table]  # test-evaluation file name -> its one-row table
    checkpoints: dict[int, bytes]
    source: str  # the record's name, for messages


# --- writing a record -----------------------------------------------------------------------


def _kind_schema(kind: str) -> pa.Schema:
    return R.arrow_schema(S.TABLES[kind][0])


def _canonical(kind: str, table: pa.Table) -> pa.Table:
    """A kind's rows in one form: its schema's columns and types, sorted by its key (a file
    written by an older schema lacks a column: it is null here, as the database holds it)."""
    columns, key = S.TABLES[kind]
    schema = R.arrow_schema(columns)
    arrays = [
        table.column(c).cast(schema.field(c).type)
        if c in table.column_names
        else pa.nulls(table.num_rows, schema.field(c).type)
        for c in columns
    ]
    t = pa.Table.from_arrays(arrays, schema=schema)
    return t.sort_by([(c, "ascending") for c in key]) if t.num_rows else t


def _digest(table: pa.Table) -> str:
    """The rows' fingerprint: equal rows (NaN and null included) give equal digests."""
    sink = io.BytesIO()
    table = table.replace_schema_metadata(None)
    with pa.ipc.new_stream(sink, table.schema) as writer:
        writer.write_table(table)
    return hashlib.sha256(sink.getvalue()).hexdigest()


def _parquet_bytes(table: pa.Table) -> bytes:
    sink = io.BytesIO()
    pq.write_table(table, sink)
    return sink.getvalue()


def _trial_tables(od: OutDir, trial_id: str) -> dict[str, pa.Table]:
    """A trial's rows of every kind in the out dir, in their canonical form."""
    found = {}
    for kind in ROW_KINDS:
        if kind == "trials":
            path = od.trial_row(trial_id)
            table = pq.read_table(path) if path.exists() else None
        elif kind == "evaluations":
            table = R.read_metric_table(od, trial_id, "evaluations")
        else:
            path = od.hyperparams(trial_id) if kind == "hyperparams" else od.falsification(trial_id)
            table = pq.read_table(path) if path.exists() else None
        if table is None:
            table = _kind_schema(kind).empty_table()
        found[kind] = _canonical(kind, table)
    return found


def _test_rows(od: OutDir, trial_id: str) -> list[tuple[dict, pa.Table]]:
    """Each kept test evaluation of a trial: (its key, its one-row table)."""
    d = od.test_evaluation(trial_id, 0, "x", None, 0).parent
    if not d.is_dir():
        return []
    found = []
    for name in sorted(os.listdir(d)):
        if m := _TEST_FILE.match(name):
            step, condition, severity, seed = m.groups()
            key = {
                "trial_id": trial_id,
                "checkpoint_step": int(step),
                "test_condition": condition,
                "test_severity": None if severity == "default" else float(severity),
                "test_seed": int(seed),
            }
            found.append((key, pq.read_table(d / name)))
    return found


def _test_table(rows: list[tuple[dict, pa.Table]]) -> pa.Table:
    """Every kept test evaluation in one table: its key columns, then its metrics."""
    if not rows:
        return pa.table({k: pa.array([], t) for k, t in _TEST_TYPES.items()})
    tables = []
    for key, metrics in rows:
        keys = {k: pa.array([key[k]], _TEST_TYPES[k]) for k in TEST_KEY}
        clash = set(keys) & set(metrics.column_names)
        if clash:
            raise ValueError(f"a test evaluation has a column named like its key: {sorted(clash)}")
        tables.append(pa.table({**keys, **{c: metrics.column(c) for c in metrics.column_names}}))
    return pa.concat_tables(tables, promote_options="default")


_TEST_TYPES = {
    "trial_id": pa.string(),
    "checkpoint_step": pa.int64(),
    "test_condition": pa.string(),
    "test_severity": pa.float64(),
    "test_seed": pa.int64(),
}


def ended_trials(out: str | Path) -> tuple[list[str], dict[str, int]]:
    """(the ended trials' ids, the count of the others by state) of an out dir."""
    rows = R.read_trial_rows(out)
    ended = sorted(t for t, r in rows.items() if r["status"] in ENDED)
    others: dict[str, int] = {}
    for r in rows.values():
        if r["status"] not in ENDED:
            others[r["status"]] = others.get(r["status"], 0) + 1
    return ended, others


def write_record(
    out: str | Path, dest: str | Path, checkpoints: Mapping[tuple[str, int], bytes], name: str = ""
) -> RecordSummary:
    """Write the record of ``out``'s ended trials to ``dest`` (``*.record.zip``), with the
    given checkpoints' bytes ((trial id, step) -> a checkpoint zip holding the actor)."""
    od, dest = OutDir(out), Path(dest)
    if not dest.name.endswith(SUFFIX):
        raise InputError(f"DEST: {dest.name!r} is not a record's name; expected a name ending {SUFFIX}")
    if not od.results.is_dir():
        raise InputError(f"{out}: no results directory; not a sweep's out dir")
    ids, left_out = ended_trials(od)
    if not ids:
        raise InputError(f"{out}: no trial has ended (completed or stopped); nothing to record")
    chosen = set(ids)
    if stray := sorted({t for t, _ in checkpoints} - chosen):
        raise ValueError(f"checkpoints of trials the record does not hold: {stray}")
    members: dict[str, bytes] = {}
    by_kind: dict[str, list[pa.Table]] = {k: [] for k in ROW_KINDS}
    tests: list[tuple[dict, pa.Table]] = []
    for tid in ids:
        for kind, table in _trial_tables(od, tid).items():
            by_kind[kind].append(table)
        spec = od.spec_file(tid)
        if not spec.is_file():
            raise InputError(f"{out}: trial {tid} has no spec.json; a record needs every trial's spec")
        members[f"specs/{tid}.json"] = spec.read_bytes()
        tests += _test_rows(od, tid)
    for kind, tables in by_kind.items():
        members[f"tables/{kind}.parquet"] = _parquet_bytes(pa.concat_tables(tables))
    members["tables/test_evaluations.parquet"] = _parquet_bytes(_test_table(tests))
    for (tid, step), data in sorted(checkpoints.items()):
        members[f"checkpoints/{tid}/step_{step}.zip"] = data
    manifest = {
        "format": FORMAT,
        "name": name,
        "trials": ids,
        "rows": {kind: sum(t.num_rows for t in by_kind[kind]) for kind in ROW_KINDS}
        | {"test_evaluations": len(tests)},
        "members": {m: hashlib.sha256(b).hexdigest() for m, b in sorted(members.items())},
    }
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as z:
        for member, data in [(MANIFEST, json.dumps(manifest, indent=1).encode()), *sorted(members.items())]:
            info = zipfile.ZipInfo(member, date_time=_ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            z.writestr(info, data)
    write_bytes(dest, buffer.getvalue())
    return RecordSummary(dest, len(ids), left_out, len(checkpoints), len(tests), len(buffer.getvalue()))


# --- reading a record -----------------------------------------------------------------------


def _damaged(path: Path, why: str) -> InputError:
    return InputError(f"record {path}: {why}; refused, nothing merged")


def read_record(path: str | Path) -> list[TrialRows]:
    """Every trial of a record, checked whole: a damaged or foreign file is bad input."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"record {path}: no such file")
    try:
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
            if bad := [n for n in names if not _MEMBER.match(n) or PurePosixPath(n).is_absolute()]:
                raise _damaged(path, f"unexpected member {bad[0]!r}")
            if len(set(names)) != len(names):
                raise _damaged(path, "a member is there twice")
            if MANIFEST not in names:
                raise _damaged(path, f"no {MANIFEST}; not a quadsweep record")
            data = {n: z.read(n) for n in names}
    except (zipfile.BadZipFile, OSError, EOFError, zlib_error()) as exc:
        raise _damaged(path, f"not a readable zip ({exc})") from None
    try:
        manifest = json.loads(data.pop(MANIFEST))
        listed = manifest["members"]
        ids = manifest["trials"]
    except (json.JSONDecodeError, KeyError, TypeError, UnicodeDecodeError):
        raise _damaged(path, f"its {MANIFEST} is not a record's manifest") from None
    if manifest.get("format") != FORMAT:
        raise _damaged(path, f"record format {manifest.get('format')!r}, expected {FORMAT}")
    if set(listed) != set(data):
        raise _damaged(path, "its members are not the ones its manifest lists")
    for member, digest in listed.items():
        if hashlib.sha256(data[member]).hexdigest() != digest:
            raise _damaged(path, f"member {member} does not match its sha256")
    try:
        tables = {k: pq.read_table(io.BytesIO(data[f"tables/{k}.parquet"])) for k in ROW_KINDS}
        tests = pq.read_table(io.BytesIO(data["tables/test_evaluations.parquet"]))
    except (KeyError, pa.ArrowException) as exc:
        raise _damaged(path, f"a table is missing or unreadable ({exc})") from None
    return _split(path, ids, tables, tests, data)


def zlib_error() -> type[Exception]:
    import zlib

    return zlib.error


def _split(path: Path, ids: list, tables: dict, tests: pa.Table, data: dict[str, bytes]) -> list[TrialRows]:
    """A record's tables, cut into its trials (each of which must be whole)."""
    chosen = set(ids)
    for kind, table in [*tables.items(), ("test_evaluations", tests)]:
        if "trial_id" not in table.column_names:
            raise _damaged(path, f"its {kind} table has no trial_id")
        if stray := set(table.column("trial_id").to_pylist()) - chosen:
            raise _damaged(path, f"its {kind} table has rows of trials it does not list ({sorted(stray)[0]})")
    trial_ids = tables["trials"].column("trial_id").to_pylist()
    if sorted(trial_ids) != sorted(chosen) or len(trial_ids) != len(ids):
        raise _damaged(path, "its trials table is not one row per listed trial")
    try:
        canonical = {k: _canonical(k, t) for k, t in tables.items()}
    except (KeyError, pa.ArrowException) as exc:
        raise _damaged(path, f"a table does not have the store's columns ({exc})") from None
    checkpoints: dict[str, dict[int, bytes]] = {t: {} for t in ids}
    for member, raw in data.items():
        if m := _CHECKPOINT_MEMBER.match(member):
            if m.group(1) not in chosen:
                raise _damaged(path, f"{member} belongs to no trial it lists")
            checkpoints[m.group(1)][int(m.group(2))] = raw
    tests_of: dict[str, dict[str, pa.Table]] = {t: {} for t in ids}
    metric_columns = [c for c in tests.column_names if c not in TEST_KEY]
    for i, key in enumerate(tests.select(list(TEST_KEY)).to_pylist()):
        sev = "default" if key["test_severity"] is None else f"{key['test_severity']:g}"
        name = f"step_{key['checkpoint_step']}_{key['test_condition']}_{sev}_seed{key['test_seed']}.parquet"
        tests_of[key["trial_id"]][name] = tests.slice(i, 1).select(metric_columns)
    found = []
    for tid in ids:
        if f"specs/{tid}.json" not in data:
            raise _damaged(path, f"trial {tid} has no spec")
        own = {k: _rows_of(t, tid) for k, t in canonical.items()}
        found.append(
            TrialRows(tid, own, data[f"specs/{tid}.json"], tests_of[tid], checkpoints[tid], path.name)
        )
    return found


def _rows_of(table: pa.Table, trial_id: str) -> pa.Table:
    import pyarrow.compute as pc

    return table.filter(pc.equal(table.column("trial_id"), trial_id))


# --- merging ----------------------------------------------------------------------------------


def _table_digests(tables: dict[str, pa.Table]) -> dict[str, str]:
    return {k: _digest(t) for k, t in tables.items()}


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
        held = TrialRows(tid, _trial_tables(od, tid), spec, tests, ckpts, str(od.root))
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
    return sorted(d / n for n in os.listdir(d) if _TEST_FILE.match(n)) if d.is_dir() else []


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
