"""A sweep's portable record (``sweep export``) and the out dirs merged from records
(``sweep merge``): the same rows and report as the sweep, a re-run that trains nothing,
idempotent merges, refusals that change nothing, and a grid run in two parts on two out
dirs merged into the whole grid's database."""

from __future__ import annotations

import hashlib
import io
import json
import os
import shutil
import socket
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from quadsweep.cli.app import app
from quadsweep.pipeline.checkpoint import read_checkpoint
from quadsweep.store import schema as S
from quadsweep.store.database import read_rows
from quadsweep.store.record import MANIFEST

pytestmark = pytest.mark.ray  # the shared sweep and the re-runs start a Ray runtime

# Columns that say when or how long, not what: a run elsewhere has other values.
TIMINGS = {"started_at", "finished_at", "train_wall_s", "train_cpu_s", "steps_per_s", "simulate_s", "stl_s"}
KINDS = ("trials", "hyperparams", "evaluations", "falsification")


def sweep(*args: str) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "quadsweep", *args]
    return subprocess.run(command, capture_output=True, text=True, timeout=600)


def cli(*args: str):
    return CliRunner().invoke(app, list(args))


def rows(out: Path, kind: str, drop: set[str] = frozenset()) -> list[tuple]:
    """Every row of one table of ``out``'s database (without the columns ``drop``), sorted."""
    columns = [c for c in S.TABLES[kind][0] if c not in drop]
    found = read_rows(out, f"SELECT {', '.join(columns)} FROM {kind} ORDER BY ALL")
    return [tuple("nan" if v != v else v for v in r.values()) for r in found]  # NaN equals NaN here


def tree(out: Path) -> dict[str, str]:
    """Every file under ``out`` with its sha256 (what a refused merge must leave as it was)."""
    return {
        str(p.relative_to(out)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(out.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def exported(small_sweep, tmp_path_factory):
    """A copy of the shared sweep, its record (exported once: no test changes either), and
    the grid; the merged records' cache in a directory of the module's own."""
    root = tmp_path_factory.mktemp("exported")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("QUADSWEEP_CACHE_DIR", str(root / "cache"))
        grid, clean = small_sweep
        out = root / "out"
        shutil.copytree(clean, out, ignore=shutil.ignore_patterns(".ray*", "ray_results"))
        record = root / "records" / "small.record.zip"
        done = cli("export", str(out), str(record))
        assert done.exit_code == 0, done.output
        yield grid, out, record


def test_a_merged_record_is_the_sweep_for_the_database_the_report_and_a_rerun(exported, tmp_path):
    grid, out, record = exported
    merged = tmp_path / "merged"
    done = cli("merge", str(record), "--out", str(merged))
    assert done.exit_code == 0, done.output
    for kind in KINDS:
        assert rows(merged, kind) == rows(out, kind), kind
    assert rows(merged, "episodes") == []  # per-episode rows do not travel
    for flags in ([], ["--paper"]):
        theirs = cli("report", str(out), "--format", "json", *flags)
        ours = cli("report", str(merged), "--format", "json", *flags)
        on_records = cli("report", str(record.parent), "--format", "json", *flags)  # a folder of records
        assert theirs.exit_code == ours.exit_code == on_records.exit_code == 0, ours.output
        assert json.loads(ours.output) == json.loads(theirs.output) == json.loads(on_records.output)
    # The report's selected checkpoints travelled (their actors): none needed training again.
    before = tree(merged)
    again = sweep("run", str(grid), "--out", str(merged))
    assert again.returncode == 0, again.stdout + again.stderr
    assert "3/3 trials completed" in again.stdout and "(3 were already done)" in again.stdout
    after = tree(merged)
    results = [k for k in before if k.startswith(("results/", "trials/", "test_evaluations/"))]
    assert results and all(after[k] == before[k] for k in results)
    assert not [k for k in after if k.startswith("trials/") and k not in before]  # no new checkpoint


def test_status_on_a_folder_of_records_names_the_folder_and_counts_the_sweeps_trials(exported):
    _, out, record = exported
    theirs = json.loads(cli("status", str(out), "--json").output)
    ours = json.loads(cli("status", str(record.parent), "--json").output)
    assert ours["name"] == "records (records)" and ours["out"] == str(record.parent)
    assert ours["counts"] == theirs["counts"]
    assert cli("status", str(record.parent)).output.startswith("records (records): no sweep running")


def test_merging_twice_changes_nothing(exported, tmp_path):
    _, _, record = exported
    merged = tmp_path / "merged"
    assert cli("merge", str(record), "--out", str(merged)).exit_code == 0
    before = {k: v for k, v in tree(merged).items() if k != "sweep.duckdb"}
    mtime = (merged / "sweep.duckdb").stat().st_mtime_ns
    twice = cli("merge", str(record), str(record), "--out", str(merged))
    assert twice.exit_code == 0, twice.output
    assert "0 new), 0 files written" in twice.output
    assert {k: v for k, v in tree(merged).items() if k != "sweep.duckdb"} == before
    assert (merged / "sweep.duckdb").stat().st_mtime_ns == mtime


def test_a_trial_whose_rows_differ_is_refused_and_nothing_is_written(exported, tmp_path):
    _, out, record = exported
    other = tmp_path / "other"
    shutil.copytree(out, other)
    trial = read_rows(other, "SELECT trial_id FROM trials WHERE algo = 'td3' ORDER BY trial_id")[0][
        "trial_id"
    ]
    path = other / "results" / trial / "evaluations.parquet"
    import pyarrow.parquet as pq

    from quadsweep.store.atomic import write_parquet

    table = pq.read_table(path)
    write_parquet(
        table.set_column(table.schema.get_field_index("ok_rise"), "ok_rise", [[1.5] * len(table)]), path
    )
    changed = tmp_path / "records" / "other.record.zip"
    assert cli("export", str(other), str(changed)).exit_code == 0
    # between two records, into a new out dir: nothing is created
    fresh = tmp_path / "fresh"
    refused = sweep("merge", str(record), str(changed), "--out", str(fresh))
    assert refused.returncode != 0 and "Traceback" not in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1 and trial in refused.stderr
    assert not fresh.exists()
    # between a record and the out dir
    merged = tmp_path / "merged"
    assert cli("merge", str(record), "--out", str(merged)).exit_code == 0
    before = tree(merged)
    refused = sweep("merge", str(changed), "--out", str(merged))
    assert refused.returncode != 0 and trial in refused.stderr and "Traceback" not in refused.stderr
    assert tree(merged) == before


@pytest.mark.parametrize("damage", ["cut short", "a flipped byte", "a foreign member", "not a zip"])
def test_a_damaged_record_is_refused_in_one_line_and_the_out_dir_stays(exported, tmp_path, damage):
    _, _, record = exported
    merged = tmp_path / "merged"
    assert cli("merge", str(record), "--out", str(merged)).exit_code == 0
    before = tree(merged)
    bad = tmp_path / "bad.record.zip"
    data = record.read_bytes()
    if damage == "cut short":
        bad.write_bytes(data[: len(data) // 2])
    elif damage == "a flipped byte":  # inside a member: its sha256 (or the zip's CRC) catches it
        with zipfile.ZipFile(record) as z:
            info = z.getinfo("tables/evaluations.parquet")
        at = info.header_offset + 30 + len(info.filename) + 100
        bad.write_bytes(data[:at] + bytes([data[at] ^ 0xFF]) + data[at + 1 :])
    elif damage == "a foreign member":
        shutil.copy(record, bad)
        with zipfile.ZipFile(bad, "a") as z:
            z.writestr("results/x/payload.pkl", b"\x80\x04K\x01.")
    else:
        bad.write_bytes(b"\x00garbage" * 100)
    refused = sweep("merge", str(bad), "--out", str(merged))
    assert refused.returncode != 0, refused.stdout
    assert "Traceback" not in refused.stderr and len(refused.stderr.strip().splitlines()) == 1
    assert str(bad) in refused.stderr
    assert tree(merged) == before


def test_a_record_holds_no_machine_path_and_no_pickle(exported, tmp_path):
    _, out, record = exported
    with zipfile.ZipFile(record) as z:
        members = {n: z.read(n) for n in z.namelist()}
    manifest = json.loads(members[MANIFEST])
    assert sorted(manifest["members"]) == sorted(n for n in members if n != MANIFEST)
    machine = [str(tmp_path), str(out), str(Path.home()), os.getcwd(), socket.gethostname(), "/tmp/", "/root"]
    for name, data in members.items():
        for text in machine:
            assert text.encode() not in data, (name, text)
        assert not data.startswith(b"\x80"), name  # a pickle's protocol opcode
        assert b"cloudpickle" not in data and b"torch" not in data, name
    checkpoints = [n for n in members if n.startswith("checkpoints/")]
    assert checkpoints  # the report's selected networks
    for name in checkpoints:
        with zipfile.ZipFile(io.BytesIO(members[name])) as z:
            assert sorted(z.namelist()) == ["actor.npz", "quadsweep.json"]
            np.load(io.BytesIO(z.read("actor.npz")), allow_pickle=False)
        trial, step = name.split("/")[1], int(name.split("_")[-1].removesuffix(".zip"))
        slim = tmp_path / "slim.zip"
        slim.write_bytes(members[name])
        full = read_checkpoint(out / "trials" / trial / "checkpoints" / f"step_{step}.zip")
        for a, b in zip(read_checkpoint(slim).actor.weights, full.actor.weights, strict=True):
            assert np.array_equal(a, b)


def test_a_grid_in_two_parts_on_two_out_dirs_merges_into_the_whole(small_sweep, tmp_path, monkeypatch):
    monkeypatch.setenv("QUADSWEEP_CACHE_DIR", str(tmp_path / "cache"))
    grid, whole = small_sweep
    spec = yaml.safe_load(grid.read_text())
    path = tmp_path / "grid.yaml"
    path.write_text(yaml.safe_dump(spec))
    records = []
    for part in ("algo=pid2", "algo=td3"):  # the PID, then both seeds of the network
        out = tmp_path / part  # a key=value folder, as a user would name a part's out dir
        done = sweep("run", str(path), "--out", str(out), "--only", part)
        assert done.returncode == 0, done.stdout + done.stderr
        records.append(tmp_path / "records" / f"{part.replace('=', '-')}.record.zip")
        assert cli("export", str(out), str(records[-1])).exit_code == 0
    merged = tmp_path / "merged"
    assert cli("merge", *map(str, records), "--out", str(merged)).exit_code == 0
    assert [r[0] for r in rows(merged, "trials")] == [r[0] for r in rows(whole, "trials")]
    for kind in KINDS:
        assert rows(merged, kind, TIMINGS | {"search_s"}) == rows(whole, kind, TIMINGS | {"search_s"}), kind


def _rounded(value):
    """A report's figures to 9 significant digits: the same records give the same tables on
    any machine, up to the last bits of a sum's order."""
    if isinstance(value, float):
        return float(f"{value:.9g}")
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_rounded(v) for v in value]
    return value


def test_the_studys_committed_tables_are_what_its_records_report(tmp_path):
    """``docs/study/tables.json`` is ``sweep report docs/study --paper`` on the committed
    records alone: a clean clone prints the same tables, with no training."""
    study = Path(__file__).resolve().parent.parent / "docs" / "study"
    out = tmp_path / "tables.json"
    result = cli("report", str(study), "--paper", "--format", "json", "--out", str(out))
    assert result.exit_code == 0, result.output
    assert _rounded(json.loads(out.read_text())) == _rounded(json.loads((study / "tables.json").read_text()))
