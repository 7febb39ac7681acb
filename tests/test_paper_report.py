"""``sweep report --paper``: the paper's tables by its labels, from a database with known rows
(each table's known values, the published rows beside ours, a table the sweep has no trials
for left out with its reason), and from real tiny trials covering every table, through the
CLI with its test-query re-evaluation."""

from __future__ import annotations

import json

import pytest
from test_report import fake_trial
from typer.testing import CliRunner

from quadsweep.cli.app import app
from quadsweep.dashboards.paper import CAPTIONS, PAPER_LABELS, build_paper
from quadsweep.dashboards.report import render_md
from quadsweep.pipeline.spec import EvalSpec, TrialSpec
from quadsweep.pipeline.trial import run_trial
from quadsweep.store.database import ingest

runner = CliRunner()


def ours(rows: list[dict]) -> list[dict]:
    return [r for r in rows if r["source"] == "ours"]


def oks(row: dict) -> tuple[float, float, float]:
    return row["ok_rise"], row["ok_offset"], row["ok_overshoot"]


@pytest.fixture()
def paper_db(tmp_path):
    """PIDs, SAC 32x32 on two observation sets, a DDPG, and SAC trained under motor failure."""
    fake_trial(
        tmp_path,
        TrialSpec(algo="pid2"),
        {(0, "nominal"): (70, 50, 90), (0, "motor_failure"): (55, 30, 80), (0, "wind"): (69, 49, 90)},
    )
    fake_trial(tmp_path, TrialSpec(algo="pid1"), {(0, "nominal"): (8, 3, 95)})
    sac = TrialSpec(algo="sac", layers=(32, 32), total_steps=300, checkpoints=3)
    fake_trial(
        tmp_path,
        sac,
        {
            (100, "nominal"): (80, 60, 95),
            (200, "nominal"): (90, 70, 97),
            (300, "nominal"): (85, 65, 96),
            (200, "wind"): (88, 66, 96),
            (200, "motor_failure"): (75, 40, 90),
        },
    )
    sac6 = TrialSpec(algo="sac", layers=(32, 32), obs="rates_err6", total_steps=100, checkpoints=1)
    fake_trial(tmp_path, sac6, {(100, "nominal"): (95, 55, 99)})
    ddpg = TrialSpec(algo="ddpg", layers=(16,), total_steps=100, checkpoints=1)
    fake_trial(tmp_path, ddpg, {(100, "nominal"): (71, 51, 94)})
    sac_f = TrialSpec(
        algo="sac", layers=(8,), train_condition="motor_failure", total_steps=100, checkpoints=1
    )
    fake_trial(tmp_path, sac_f, {(100, "motor_failure"): (58, 35, 81), (100, "nominal"): (75, 55, 92)})
    ingest(tmp_path)
    return tmp_path


def test_each_paper_table_holds_its_known_rows_with_the_published_ones_beside(paper_db):
    report = build_paper(paper_db, test_seed=None)
    assert list(report.tables) == [
        "pidnnnominal",
        "perfsaciterations",
        "influencedim",
        "architectures_iterations",
        "robustnonnominal",
        "failnonnomnonnom",
        "failnonnomnom",
        "architectures",
    ]
    assert report.titles["pidnnnominal"] == CAPTIONS["pidnnnominal"]
    nominal = report.tables["pidnnnominal"]
    # ours, then the paper's row for the same controller
    assert [(r["controller"].split()[0], r["source"]) for r in nominal] == [
        ("pid2", "ours"), ("pid2", "published"), ("pid1", "ours"), ("pid1", "published"),
        ("ddpg", "ours"), ("ddpg", "published"), ("sac", "ours"), ("sac", "published"),
    ]  # fmt: skip
    # SAC's best: err3 @ 200 (rates_err6 misses PID2's OK offset, so the rule does not admit it)
    assert oks(ours(nominal)[3]) == (90, 70, 97) and ours(nominal)[3]["ok_sum"] == 257
    assert oks(nominal[7]) == (97.35, 99.54, 96.55)  # the paper's SAC row
    # the convergence table: every checkpoint of SAC 32x32 err3, in step order
    assert [(r["step"], oks(r)) for r in report.tables["perfsaciterations"]] == [
        (100, (80, 60, 95)), (200, (90, 70, 97)), (300, (85, 65, 96)),
    ]  # fmt: skip
    influence = report.tables["influencedim"]
    assert [(r["obs"], r["source"]) for r in influence if r["controller"].startswith("sac")] == [
        ("err3", "ours"), ("err3", "published"), ("rates_err6", "ours"), ("rates_err6", "published"),
    ]  # fmt: skip
    robust = report.tables["robustnonnominal"]
    wind = [r for r in robust if r["condition"] == "wind"]
    assert oks(wind[0]) == (88, 66, 96) and wind[1]["controller"] == "sac (published)"
    assert oks(wind[1]) == (98.50, 97.40, 98.48)
    (fail,) = ours(report.tables["failnonnomnonnom"])
    (fail_nom,) = ours(report.tables["failnonnomnom"])
    assert oks(fail) == (58, 35, 81) and oks(fail_nom) == (75, 55, 92)
    grid = report.tables["architectures"]
    cells = {(r["controller"].split()[0], r["obs"], r["depth"], r["width"]) for r in grid}
    assert cells == {("sac", "err3", 2, 32), ("sac", "rates_err6", 2, 32), ("ddpg", "err3", 1, 16)}
    notes = "\n".join(report.notes)
    assert "windnonnomnonnom omitted: the sweep trained no network under wind" in notes
    assert "perfsaciterations: the paper gives no figures for it" in notes
    assert "influencedim: the paper gives only the three OK columns" in notes
    text = render_md(report, {})
    assert f"## {CAPTIONS['pidnnnominal']} (`pidnnnominal`)" in text and "OK sum" in text


def test_a_sweep_without_the_trials_of_a_table_leaves_it_out_with_one_line(paper_db, tmp_path):
    only_pids = tmp_path / "pids"
    fake_trial(only_pids, TrialSpec(algo="pid2"), {(0, "nominal"): (70, 50, 90)})
    ingest(only_pids)
    report = build_paper(only_pids, test_seed=None)
    assert list(report.tables) == ["pidnnnominal"]
    omitted = [n for n in report.notes if " omitted: " in n]
    assert {n.split()[0] for n in omitted} == set(PAPER_LABELS) - {"pidnnnominal"}
    assert all("\n" not in n for n in omitted)


def test_tiny_trials_give_every_key_of_the_paper_report_on_test_queries(tmp_path):
    ev = EvalSpec(queries=2, test_conditions=("nominal", "motor_failure", "wind"), horizon_s=2.0)
    tiny = {"learning_starts": 50, "batch_size": 32}
    specs = [TrialSpec(algo="pid2", eval=ev), TrialSpec(algo="pid1", eval=ev)]
    for obs in ("err3", "rates_err6"):
        specs.append(
            TrialSpec(
                algo="sac",
                layers=(32, 32),
                obs=obs,
                total_steps=300,
                checkpoints=2,
                hyperparams=tiny,
                eval=ev,
            )
        )
    for condition in ("motor_failure", "wind"):
        specs.append(
            TrialSpec(
                algo="ddpg",
                layers=(8,),
                obs="err3+paper",
                train_condition=condition,
                total_steps=200,
                checkpoints=1,
                hyperparams=tiny,
                eval=ev,
            )
        )
    for spec in specs:
        run_trial(spec, tmp_path, raise_errors=True, curves=False)
    ingest(tmp_path)
    result = runner.invoke(app, ["report", str(tmp_path), "--paper", "--format", "json", "--test-seed", "7"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert list(data["tables"]) == list(PAPER_LABELS)
    assert data["captions"]["influencedim"] == CAPTIONS["influencedim"]
    assert any("re-evaluated on test seed 7" in n for n in data["notes"])
    # a selected row is its checkpoint's evaluation on the test queries, kept for the next report
    nominal = data["tables"]["pidnnnominal"]
    row = next(r for r in nominal if r["source"] == "ours" and r["controller"].startswith("sac"))
    kept = (tmp_path / "test_evaluations" / row["trial_id"]).glob(f"step_{row['checkpoint_step']}_*seed7*")
    kept = list(kept)
    assert kept
    again = runner.invoke(app, ["report", str(tmp_path), "--paper", "--format", "json", "--test-seed", "7"])
    assert json.loads(again.output)["tables"] == data["tables"]
    md = runner.invoke(app, ["report", str(tmp_path), "--paper", "--out", str(tmp_path / "paper.md")])
    assert md.exit_code == 0, md.output
    assert (tmp_path / "paper_figures" / "architectures.png").exists()
