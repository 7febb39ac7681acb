"""``sweep train``, ``sweep evaluate`` and ``sweep ingest`` through the CLI."""

from __future__ import annotations

import json

import duckdb
from typer.testing import CliRunner

from quadsweep.cli.app import app
from quadsweep.store.schema import TABLE_METRICS

runner = CliRunner()


def test_train_evaluate_ingest(tmp_path):
    config = tmp_path / "trial.yaml"
    config.write_text(
        "algo: td3\nlayers: [8]\ntotal_steps: 120\ncheckpoints: 2\n"
        "hyperparams: {learning_starts: 20, batch_size: 16}\neval: {queries: 3, horizon_s: 2.0}\n"
    )
    out = tmp_path / "out"
    result = runner.invoke(app, ["train", "--config", str(config), "--seed", "5", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "completed: 2 checkpoint(s)" in result.output
    con = duckdb.connect(str(out / "sweep.duckdb"), read_only=True)
    assert con.execute("SELECT algo, seed, total_steps FROM trials").fetchall() == [("td3", 5, 120)]
    assert con.execute("SELECT count(*) FROM evaluations").fetchall() == [(2,)]
    con.close()
    ckpt = next(out.glob("trials/*/checkpoints/step_120.zip"))
    result = runner.invoke(app, ["evaluate", "--controller", str(ckpt), "--queries", "3", "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert set(data) == {"controller", "condition", "severity", "metrics", "timing"}
    assert data["severity"] == 0.0  # nominal
    assert list(data["metrics"]) == list(TABLE_METRICS)  # the nine columns, then chatter
    assert set(data["timing"]) == {"simulate_s", "stl_s", "total_s"}
    result = runner.invoke(app, ["ingest", str(out)])
    assert result.exit_code == 0 and "1 trials (0 updated), 2 evaluations" in result.output


def test_evaluate_pid_json_is_deterministic():
    args = ["evaluate", "--controller", "pid2", "--queries", "5", "--seed", "3", "--json"]
    a = json.loads(runner.invoke(app, args).output)["metrics"]
    b = json.loads(runner.invoke(app, args).output)["metrics"]
    assert a == b and 0 <= a["ok_rise"] <= 100


def test_evaluate_flies_the_given_allocation():
    args = ["evaluate", "--controller", "pid2", "--condition", "motor_failure", "--queries", "5", "--json"]
    plain = json.loads(runner.invoke(app, args).output)["metrics"]
    mixer = json.loads(runner.invoke(app, [*args, "--allocation", "mixer"]).output)["metrics"]
    desaturated = json.loads(runner.invoke(app, [*args, "--allocation", "desaturate"]).output)["metrics"]
    assert plain == mixer != desaturated  # motor 1 saturates in these episodes; the allocation acts


def test_trial_bad_input(tmp_path):
    cases = [
        (["train", "--algo", "sax", "--out", str(tmp_path)], "algo: unknown value 'sax'"),
        (["train", "--algo", "sac", "--layers", "32,a", "--out", str(tmp_path)], "--layers '32,a'"),
        (["train", "--algo", "sac", "--total-steps", "100", "--checkpoints", "3"], "not divisible"),
        (["evaluate", "--controller", "pid3"], "controller pid3: no such file"),
        (["evaluate", "--controller", "pid2", "--condition", "rain"], "unknown value 'rain'"),
        (["ingest", str(tmp_path / "nothing")], "no results directory"),
        (
            ["evaluate", "--controller", "pid2", "--allocation", "ideal"],
            "--allocation: unknown allocation 'ideal'",
        ),
    ]
    for args, message in cases:
        result = runner.invoke(app, args)
        assert result.exit_code == 2, (args, result.output)
        assert message in result.output and "Traceback" not in result.output


def test_a_bug_keeps_its_traceback_while_bad_input_is_one_line(monkeypatch):
    import quadsweep.pipeline.evaluate
    import quadsweep.pipeline.trial  # noqa: F401 - bound to the real function before the patch, not after

    def broken(*args, **kwargs):
        raise ValueError("operands could not be broadcast together")  # numpy's kind of error

    monkeypatch.setattr(quadsweep.pipeline.evaluate, "evaluate_controller", broken)
    result = runner.invoke(app, ["evaluate", "--controller", "pid2", "--queries", "2"])
    assert result.exit_code == 1 and isinstance(result.exception, ValueError)
    assert "broadcast" in str(result.exception)
    bad = runner.invoke(app, ["evaluate", "--controller", "pid2", "--queries", "0"])
    assert bad.exit_code == 2 and bad.output.count("\n") == 1 and "eval.queries" in bad.output
