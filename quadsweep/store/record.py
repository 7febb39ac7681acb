"""A sweep's portable record: one zip file that holds what the database and the report need
of every ended trial, and how one is read back, checked whole.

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

Reading one checks it whole: each member against its sha256, its tables against the store's
columns, every row against the trials it lists (:func:`read_record`). Merging records into
an out dir is :mod:`quadsweep.store.merge`.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
import zipfile
import zlib
from collections.abc import Mapping
from pathlib import Path, PurePosixPath
from typing import NamedTuple

import pyarrow as pa
import pyarrow.parquet as pq

from quadsweep.errors import InputError
from quadsweep.store import results as R
from quadsweep.store import schema as S
from quadsweep.store.atomic import write_bytes
from quadsweep.store.outdir import OutDir

FORMAT = 1
SUFFIX = ".record.zip"
MANIFEST = "record.json"
ENDED = ("completed", "stopped")
# The kinds of row a record carries, by their table in the record and the database.
ROW_KINDS = ("trials", "hyperparams", "evaluations", "falsification")
TEST_KEY = ("trial_id", "checkpoint_step", "test_condition", "test_severity", "test_seed")
TIMINGS = ("simulate_s", "stl_s")  # how long an evaluation took: not one of its figures
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)  # every member's stamp: the same sweep gives the same bytes
TEST_FILE = re.compile(r"^step_(\d+)_(.+)_([^_]+)_seed(-?\d+)\.parquet$")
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


def canonical(kind: str, table: pa.Table) -> pa.Table:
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


def rows_digest(table: pa.Table) -> str:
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


def trial_tables(od: OutDir, trial_id: str) -> dict[str, pa.Table]:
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
        found[kind] = canonical(kind, table)
    return found


def _test_rows(od: OutDir, trial_id: str) -> list[tuple[dict, pa.Table]]:
    """Each kept test evaluation of a trial: (its key, its one-row table)."""
    d = od.test_evaluation(trial_id, 0, "x", None, 0).parent
    if not d.is_dir():
        return []
    found = []
    for name in sorted(os.listdir(d)):
        if m := TEST_FILE.match(name):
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
        for kind, table in trial_tables(od, tid).items():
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
    except (zipfile.BadZipFile, OSError, EOFError, zlib.error) as exc:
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
        whole = {k: canonical(k, t) for k, t in tables.items()}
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
        own = {k: _rows_of(t, tid) for k, t in whole.items()}
        found.append(
            TrialRows(tid, own, data[f"specs/{tid}.json"], tests_of[tid], checkpoints[tid], path.name)
        )
    return found


def _rows_of(table: pa.Table, trial_id: str) -> pa.Table:
    import pyarrow.compute as pc

    return table.filter(pc.equal(table.column("trial_id"), trial_id))
