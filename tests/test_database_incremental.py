"""The incremental ingest (quadsweep.store.database) against a fresh one: after any sequence of
checkpoints, rewrites, interruptions, compactions (whole, or crashed half-way), failures and
re-runs, the database it keeps holds the same rows, row for row, as one built from scratch
from the same files."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadsweep.store import results as R
from quadsweep.store import schema as S
from quadsweep.store.database import ingest, open_readonly

TABLES = ("trials", "hyperparams", "evaluations", "episodes", "falsification")


def _learned_trial(tiny: Path) -> Path:
    """The tiny sweep's TD3 trial: the one with two checkpoints (compacted: it completed)."""
    return next(d for d in (tiny / "results").iterdir() if len(R.evaluated_steps(tiny, d.name)) == 2)


def _rows(out: Path) -> dict[str, list[tuple]]:
    con = open_readonly(out)
    try:
        return {t: sorted(map(repr, con.execute(f"SELECT * FROM {t}").fetchall())) for t in TABLES}
    finally:
        con.close()


def _write(table: pa.Table, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    pq.write_table(table, tmp)
    tmp.replace(path)


def _with(table: pa.Table, **columns) -> pa.Table:
    for name, value in columns.items():
        i = table.schema.get_field_index(name)
        table = table.set_column(
            i, table.schema.field(i), pa.array([value] * len(table), table.schema.field(i).type)
        )
    return table


class Tree:
    """A trial's results directory, changed the ways a trial changes it."""

    def __init__(self, d: Path):
        self.d = d
        first = min(R.evaluated_steps(d.parent.parent, d.name))

        def one_step(kind):
            table = R.read_metric_table(d.parent.parent, d.name, kind)
            return table.filter(pc.equal(table["checkpoint_step"], first))

        self.evaluations = one_step("evaluations")
        self.episodes = one_step("episodes")
        self.trial = pq.read_table(d / "trial.parquet")

    def checkpoint(self, step: int, score: float) -> None:  # episodes first, as run_trial writes them
        _write(_with(self.episodes, checkpoint_step=step), self.d / f"episodes_{step}.parquet")
        _write(
            _with(self.evaluations, checkpoint_step=step, stl_score=score),
            self.d / f"evaluations_{step}.parquet",
        )

    def interrupted(self, step: int) -> None:  # killed between the pair's renames
        _write(_with(self.episodes, checkpoint_step=step), self.d / f"episodes_{step}.parquet")

    def status(self, status: str) -> None:
        _write(_with(self.trial, status=status), self.d / "trial.parquet")

    def failed(self) -> None:  # what run_trial does on a failure
        R.remove_checkpoint_rows(self.d.parent.parent, self.d.name)
        self.status("failed")

    def compacted(self) -> None:  # what an ending trial does
        R.compact(self.d.parent.parent, self.d.name)

    def compaction_crashed(self, kinds: int) -> None:  # killed after writing `kinds` merged files
        for kind in ("episodes", "evaluations")[:kinds]:
            table = R.read_metric_table(self.d.parent.parent, self.d.name, kind)
            if table is not None:
                _write(table, self.d / f"{kind}.parquet")

    def falsified(self, value: float) -> None:
        row = {c: None for c in S.FALSIFICATION}
        key = (
            "trial_id",
            "checkpoint_step",
            "test_condition",
            "severity",
            "optimizer",
            "budget",
            "search_seed",
        )
        row.update(zip(key, (self.d.name, 1000, "nominal", 0.0, "cma", 10, 0), strict=True))
        row.update(objective="all", worst_robustness=value)
        from quadsweep.store.results import arrow_schema

        _write(
            pa.Table.from_pylist([row], schema=arrow_schema(S.FALSIFICATION)),
            self.d / "falsification.parquet",
        )


operations = st.lists(
    st.one_of(
        st.tuples(st.just("checkpoint"), st.integers(1, 4).map(lambda k: 1000 * k), st.floats(0, 100)),
        st.tuples(st.just("interrupted"), st.integers(1, 4).map(lambda k: 1000 * k)),
        st.tuples(st.just("status"), st.sampled_from(["running", "completed", "stopped", "failed"])),
        st.tuples(st.just("failed")),
        st.tuples(st.just("compacted")),
        st.tuples(st.just("compaction_crashed"), st.integers(1, 2)),
        st.tuples(st.just("falsified"), st.floats(-1, 1)),
        st.tuples(st.just("ingest"), st.booleans()),
    ),
    min_size=1,
    max_size=12,
)


@settings(
    max_examples=25,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(ops=operations)
def test_incremental_ingest_equals_a_fresh_one(tmp_path_factory, tiny_sweep_db, ops):
    base = tmp_path_factory.mktemp("incremental")
    source = _learned_trial(tiny_sweep_db)
    shutil.copytree(source, base / "results" / source.name)
    tree = Tree(base / "results" / source.name)
    others = [d for d in (tiny_sweep_db / "results").iterdir() if d != source]
    for d in others:
        shutil.copytree(d, base / "results" / d.name)
    ingest(base)
    for op, *args in ops:
        if op == "ingest":
            ingest(base, trials=[source.name] if args[0] else None)
        else:
            getattr(tree, op)(*args)
    ingest(base, trials=[source.name])
    fresh = tmp_path_factory.mktemp("fresh")
    shutil.copytree(base / "results", fresh / "results")
    ingest(fresh)
    assert _rows(base) == _rows(fresh)


def test_a_settled_trial_keeps_its_rows_and_a_new_checkpoint_loads(tmp_path, tiny_sweep_db):
    shutil.copytree(tiny_sweep_db / "results", tmp_path / "results")
    first = ingest(tmp_path)
    past = 1_000_000_000  # 2001: long settled
    for d in (tmp_path / "results").iterdir():
        os.utime(d, ns=(past, past))
    assert ingest(tmp_path).changed == 0  # the files are as loaded; the settled mtimes are recorded
    con = open_readonly(tmp_path)
    assert {fp for (fp,) in con.execute("SELECT fingerprint FROM ingested").fetchall()} == {str(past)}
    con.close()
    tree = Tree(_learned_trial(tmp_path))
    tree.checkpoint(9000, 50.0)  # renamed into the directory: its mtime moves to now
    after = ingest(tmp_path, trials=[tree.d.name])
    assert after.changed == 1 and after.evaluations == first.evaluations + len(tree.evaluations)


def test_a_file_damaged_in_place_is_seen_though_its_directory_looks_settled(tmp_path, tiny_sweep_db):
    shutil.copytree(tiny_sweep_db / "results", tmp_path / "results")
    ingest(tmp_path)
    d = Tree(_learned_trial(tmp_path)).d
    past = 1_000_000_000
    os.utime(d, ns=(past, past))
    ingest(tmp_path)
    victim = sorted(d.glob("evaluations*.parquet"))[0]
    victim.write_bytes(victim.read_bytes()[:100])  # in place: the directory's mtime stays
    os.utime(d, ns=(past, past))
    summary = ingest(tmp_path)
    assert [x.path for x in summary.damaged] == [victim]


def test_a_rebuild_holds_the_same_rows_and_a_reader_never_blocks_it(tmp_path, tiny_sweep_db):
    from quadsweep.store.database import db_path, rebuild

    shutil.copytree(tiny_sweep_db / "results", tmp_path / "results")
    ingest(tmp_path)
    tree = Tree(_learned_trial(tmp_path))
    for step in (5000, 6000, 7000):  # rows appended and replaced, as a sweep's driver does
        tree.checkpoint(step, 10.0)
        ingest(tmp_path, trials=[tree.d.name])
        tree.checkpoint(step, 20.0)
        ingest(tmp_path, trials=[tree.d.name])
    before = _rows(tmp_path)
    reader = open_readonly(tmp_path)  # a notebook holding the old file
    try:
        summary = rebuild(tmp_path)
        old = reader.execute("SELECT count(*) FROM evaluations").fetchall()[0][0]
    finally:
        reader.close()
    assert _rows(tmp_path) == before and old == summary.evaluations
    fresh = tmp_path / "fresh"
    shutil.copytree(tmp_path / "results", fresh / "results")
    ingest(fresh)
    assert _rows(fresh) == before
    assert db_path(tmp_path).stat().st_size <= db_path(fresh).stat().st_size
    assert not list(tmp_path.glob(".sweep.duckdb.rebuild*"))


def test_an_out_dir_under_a_key_value_folder_loads_as_any_other(tmp_path, tiny_sweep_db):
    """DuckDB reads ``.../seed=0/...`` as a hive partition unless told not to."""
    out = tmp_path / "seed=0" / "algo=td3"
    shutil.copytree(tiny_sweep_db / "results", out / "results")
    plain = tmp_path / "plain"
    shutil.copytree(tiny_sweep_db / "results", plain / "results")
    assert ingest(out) == ingest(plain)
    con = open_readonly(out)
    try:
        columns = {r[0] for r in con.execute("SELECT column_name FROM information_schema.columns").fetchall()}
    finally:
        con.close()
    assert "seed" not in columns - set(S.TRIALS) and "algo" not in columns - set(S.TRIALS)
    assert {"trial_id", "checkpoint_step"} <= columns
