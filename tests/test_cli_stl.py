"""``sweep stl eval`` and ``sweep stl observe`` on real files, through the real CLI."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from typer.testing import CliRunner

from quadsweep.cli.app import app

runner = CliRunner()


@pytest.fixture()
def tiny_trace(tmp_path):
    path = tmp_path / "trace.csv"
    path.write_text("t,x,y\n0,1,0\n1,0x1.8p+1,1\n2,2,0\n3,5,1\n")  # 0x1.8p+1 == 3.0
    return path


def test_eval_formula_json(tiny_trace):
    result = runner.invoke(app, ["stl", "eval", "G[0,1](x > 1.5)", "--trace", str(tiny_trace), "--json"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.output) == {"t": [0, 1, 2, 3], "value": [False, True, True, True]}
    result = runner.invoke(
        app,
        [
            "stl",
            "eval",
            "G[0,1](x > c)",
            "--trace",
            str(tiny_trace),
            "--robust",
            "--json",
            "--param",
            "c=1.5",
        ],
    )
    assert json.loads(result.output)["value"] == [-0.5, 0.5, 0.5, 3.5]
    result = runner.invoke(app, ["stl", "eval", "On[-1,0] Min x", "--trace", str(tiny_trace), "--json"])
    assert "-Infinity" in result.output
    assert json.loads(result.output)["value"] == [float("-inf"), 1, 2, 2]


def test_eval_spec_file_exports(tmp_path, tiny_trace):
    spec = tmp_path / "s.stl"
    spec.write_text("param c = 1.5\nsignal x, y\nexport high = x > c\nexport peak = On[0,1] Max x\n")
    result = runner.invoke(
        app, ["stl", "eval", str(spec), "--trace", str(tiny_trace), "--json", "--param", "c=2.5"]
    )
    assert result.exit_code == 0, result.output
    out = json.loads(result.output)
    assert out["high"] == [False, True, False, True] and out["peak"] == [3, 3, 5, 5]
    text = runner.invoke(app, ["stl", "eval", str(spec), "--trace", str(tiny_trace)]).output
    assert text.splitlines()[0] == "t\thigh\tpeak" and text.splitlines()[2] == "1\ttrue\t3"


def test_observe_golden_json(golden_dir):
    result = runner.invoke(
        app,
        [
            "stl",
            "observe",
            "--trace",
            str(golden_dir / "signals.csv"),
            "--queries",
            str(golden_dir / "queries.csv"),
            "--json",
        ],
    )
    assert result.exit_code == 0, result.output
    got = json.loads(result.output)
    want = json.loads((golden_dir / "expected.json").read_text())["published_tables/full"]["axes"]
    assert got == want


def test_observe_parquet_trace_with_query_columns(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    t = np.arange(300) * 0.01
    q = np.where(np.arange(300) >= 100, 0.2, 0.0)
    x = np.where(np.arange(300) >= 110, 0.2, 0.0)
    zeros = np.zeros_like(t)
    table = pa.table(
        {"t": t, "p": x, "q": zeros, "r": zeros, "query_p": q, "query_q": zeros, "query_r": zeros}
    )
    path = tmp_path / "trace.parquet"
    pq.write_table(table, path)
    result = runner.invoke(app, ["stl", "observe", "--trace", str(path), "--json"])
    out = json.loads(result.output)
    assert out["p"]["n_stable_plateaus"] == 1 and out["p"]["rising_time_avg_s"] == 0.1
    assert out["q"]["rising_time_avg_s"] is None


@pytest.mark.parametrize(
    "args, message",
    [
        (["eval", "G[0,1](x >)", "--trace", "{trace}"], "line 1, column 11: unexpected ')'"),
        (["eval", "z > 0", "--trace", "{trace}"], "unknown name 'z'"),
        (["eval", "x > 0", "--trace", "/nonexistent.csv"], "does not exist"),
        (["eval", "x > c", "--trace", "{trace}", "--param", "c"], "--param 'c': expected NAME=NUMBER"),
        (["observe", "--trace", "{trace}"], "missing column(s) p, q, r"),
        (["eval", "x > 0", "--trace", "{unsorted}"], "column t, row 2: unsorted time"),
    ],
)
def test_bad_input_is_one_line_without_traceback(tmp_path, tiny_trace, args, message):
    unsorted = tmp_path / "unsorted.csv"
    unsorted.write_text("t,x\n0,1\n2,1\n1,1\n")
    args = [a.format(trace=tiny_trace, unsorted=unsorted) for a in args]
    result = runner.invoke(app, ["stl", *args])
    assert result.exit_code == 2
    assert message in result.output
    assert "Traceback" not in result.output


def test_console_script_exit_code_and_stderr(tiny_trace):
    proc = subprocess.run(
        [sys.executable, "-m", "quadsweep", "stl", "eval", "F[2,1](x > 0)", "--trace", str(tiny_trace)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert proc.stderr.startswith("error: line 1, column 2: empty window [2.0, 1.0]")
    assert "Traceback" not in proc.stderr and proc.stdout == ""
