"""``sweep sql``: one read-only query on a real sweep's database, as a table, CSV or JSON
lines; bad SQL and writes are one line."""

from __future__ import annotations

import csv
import io
import json

from typer.testing import CliRunner

from quadsweep.cli.app import app

runner = CliRunner()
COUNT = "SELECT algo, count(*) AS n FROM trials GROUP BY algo ORDER BY algo"


def test_a_query_prints_its_rows_in_each_format(tiny_sweep_db):
    table = runner.invoke(app, ["sql", str(tiny_sweep_db), COUNT])
    assert table.exit_code == 0, table.output
    assert "pid1" in table.output and "td3" in table.output
    as_csv = runner.invoke(app, ["sql", str(tiny_sweep_db), COUNT, "--format", "csv"]).output
    rows = list(csv.reader(io.StringIO(as_csv)))
    assert rows == [["algo", "n"], ["pid1", "1"], ["pid2", "1"], ["td3", "1"]]
    lines = runner.invoke(app, ["sql", str(tiny_sweep_db), COUNT, "--format", "json"]).output.splitlines()
    assert [json.loads(line) for line in lines] == [
        {"algo": "pid1", "n": 1}, {"algo": "pid2", "n": 1}, {"algo": "td3", "n": 1}
    ]  # fmt: skip


def test_bad_sql_and_writes_are_one_line(tiny_sweep_db, tmp_path):
    for query in ("SELEC 1", "DELETE FROM trials"):
        result = runner.invoke(app, ["sql", str(tiny_sweep_db), query])
        assert result.exit_code == 2 and result.output.count("\n") == 1, result.output
        assert result.output.startswith("error: query: ")
    count = ["sql", str(tiny_sweep_db), "SELECT count(*) AS n FROM trials", "--format", "csv"]
    assert runner.invoke(app, count).output == "n\n3\n"
    missing = runner.invoke(app, ["sql", str(tmp_path), "SELECT 1"])
    assert missing.exit_code == 2 and "no experiment database" in missing.output
