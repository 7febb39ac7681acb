"""``sweep report`` and the dashboard's data: tables from a database with known rows, the
formats, the figures, the refusal of other URIs, and bad input."""

from __future__ import annotations

import json
import math
from datetime import datetime

import duckdb
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from quadsweep.cli.app import app
from quadsweep.dashboards.hiplot_app import create_app, experiment_uri
from quadsweep.dashboards.recipes import recipe_label
from quadsweep.dashboards.report import render_md, write_report
from quadsweep.dashboards.tables import RULE, SELECTION_RULE, build_report, select_best
from quadsweep.env.conditions import default_severity
from quadsweep.env.params import get_preset
from quadsweep.pipeline.clock import TrainTime
from quadsweep.pipeline.selection import OK
from quadsweep.pipeline.spec import EvalSpec, TrialSpec
from quadsweep.pipeline.trial_state import trial_row
from quadsweep.store import results as R
from quadsweep.store import schema as S
from quadsweep.store.database import ingest

runner = CliRunner()
EVAL = EvalSpec(queries=3, test_conditions=("nominal", "motor_failure"), horizon_s=2.0)


def fake_trial(out, spec: TrialSpec, evaluations: dict[tuple[int, str], tuple[float, float, float]]):
    """Rows with known OK columns, written the way a trial writes them."""
    now = datetime(2026, 1, 1)
    R.write_trial(out, trial_row(spec, "completed", "", now, now, TrainTime(1.0, 1.0), 1.0, 1))
    steps = sorted({s for s, _ in evaluations})
    for step in steps:
        evs, eps = [], []
        for (s, cond), (rise, off, ovs) in evaluations.items():
            if s != step:
                continue
            key = {
                "trial_id": spec.trial_id,
                "checkpoint_step": step,
                "test_condition": cond,
                S.SEVERITY: default_severity(cond, get_preset(spec.model)),
            }
            metrics = {m: 1.0 for m in S.METRICS}
            metrics.update(ok_rise=rise, ok_offset=off, ok_overshoot=ovs)
            metrics.update({m: 0.0 for m in S.PER_AXIS_METRICS})  # every axis alike
            metrics.update(
                {f"{ok}_{a}": v for ok, v in zip(OK, (rise, off, ovs), strict=True) for a in S.AXIS_NAMES}
            )
            evs.append(
                {
                    **key,
                    **metrics,
                    "stl_score": (rise + off + ovs) / 3,
                    "mean_reward": -0.1,
                    "chatter": 0.1,
                    "n_plateaus": 10,
                    "n_episodes": 1,
                    "diverged": 0,
                    "left_bounds": 0,
                    "query_class": "easy",
                    "eval_seed": 0,
                    "stl_preset": "published",
                    "simulate_s": 0.1,
                    "stl_s": 0.1,
                }
            )
            eps.append(
                {
                    **key,
                    "episode": [0],
                    "axis": ["p"],
                    **{c: [1] for c in S.EPISODES if c not in (*S.EVALUATION_KEY, "episode", "axis")},
                }
            )
        R.write_checkpoint(out, spec.trial_id, step, evs, eps)


@pytest.fixture()
def known_db(tmp_path):
    pid2 = TrialSpec(algo="pid2")
    fake_trial(tmp_path, pid2, {(0, "nominal"): (70, 50, 90), (0, "motor_failure"): (55, 30, 80)})
    fake_trial(tmp_path, TrialSpec(algo="pid1"), {(0, "nominal"): (8, 3, 95)})
    sac = TrialSpec(algo="sac", layers=(32, 32), total_steps=200, checkpoints=2)
    fake_trial(
        tmp_path,
        sac,
        {
            (100, "nominal"): (80, 60, 95),
            (100, "motor_failure"): (60, 20, 85),
            (200, "nominal"): (90, 40, 99),  # higher OK rise, but below PID2's OK offset
        },
    )
    td3 = TrialSpec(algo="td3", layers=(16,), total_steps=200, checkpoints=2)
    fake_trial(tmp_path, td3, {(100, "nominal"): (60, 70, 80), (200, "nominal"): (65, 10, 85)})
    sac_f = TrialSpec(
        algo="sac", layers=(8,), train_condition="motor_failure", total_steps=100, checkpoints=1
    )
    fake_trial(tmp_path, sac_f, {(100, "motor_failure"): (58, 35, 81), (100, "nominal"): (75, 55, 92)})
    ingest(tmp_path)
    return tmp_path


def test_tables_follow_the_papers_selection(known_db):
    report = build_report(known_db)
    names = list(report.tables)
    assert names == ["pids_and_best_networks", "robustness", "trained_under_motor_failure", "per_axis"]
    # per_axis: every row of the main tables once, with the axes' columns
    assert len(report.tables["per_axis"]) == 8
    assert all(r["ok_rise_q"] == r["ok_rise"] for r in report.tables["per_axis"])
    main = report.tables["pids_and_best_networks"]
    assert [r["controller"] for r in main] == [
        "pid2",
        "pid1",
        "sac 32x32 err3 seed 0 @ 100",
        "td3 16 err3 seed 0 @ 100",
    ]
    # sac: the checkpoint the rule admits; td3: none admitted, the higher STL score
    assert [r["ok_rise"] for r in main] == [70, 8, 80, 60]
    assert any("td3: no checkpoint is admitted by the rule" in n for n in report.notes)
    assert all(r[S.CHATTER] == 0.1 for r in main)
    robust = report.tables["robustness"]
    assert [(r["controller"], r["condition"], r["ok_rise"]) for r in robust] == [
        ("sac 32x32 err3 seed 0 @ 100", "motor_failure", 60),
        ("pid2", "motor_failure", 55),
    ]
    failure = report.tables["trained_under_motor_failure"]
    assert [(r["condition"], r["ok_rise"]) for r in failure] == [("motor_failure", 58), ("nominal", 75)]
    assert any("observation_sets omitted: the sweep trained a single" in n for n in report.notes)
    assert any("trained_under_wind omitted" in n for n in report.notes)


def test_json_csv_md_formats(known_db):
    data = json.loads(write_report(known_db, "json", None))
    assert list(data) == ["tables"]
    row = data["tables"]["pids_and_best_networks"][0]
    assert {"controller", "condition", *S.METRICS} <= set(row)
    assert row["controller"] == "pid2" and row["ok_offset"] == 50
    csv_text = write_report(known_db, "csv", None)
    assert csv_text.splitlines()[0] == "table,controller,condition,severity," + ",".join(
        (*S.TABLE_METRICS, *S.PER_AXIS_METRICS, S.WORST_ROBUSTNESS)
    )
    assert len(csv_text.splitlines()) == 1 + 4 + 2 + 2 + 8  # the last 8: the per_axis table
    published = write_report(known_db, "csv", None, compare_published=True)
    assert "pid2 (published),nominal,0.0,70.52,0.52,100.0" in published


def test_the_published_data_file_holds_every_table_of_the_paper():
    from quadsweep.dashboards.published import PUBLISHED_PID_ROWS, published

    data = published()
    tables, columns = data["tables"], data["columns"]
    assert columns == list(S.METRICS) and "published-tables.md" in data["source"]
    paper = {"pidnnnominal", "perfsaciterations", "influencedim", "architectures_iterations"}
    paper.add("robustnonnominal")
    paper |= {f"{c}nonnom{t}" for c in ("fail", "wind") for t in ("nonnom", "nom")}
    assert set(tables) | set(data["not_given"]) == paper and not set(tables) & set(data["not_given"])
    for label, rows in tables.items():
        width = 3 if label in data["partial"] else 9
        assert rows and all(sum(c in r for c in columns) == width for r in rows), label
    assert PUBLISHED_PID_ROWS[("pid2", "nominal")][:3] == (70.52, 0.52, 100.0)
    assert PUBLISHED_PID_ROWS[("pid1", "motor_failure")][-1] == 70.45


def _published_nominal_rows() -> dict[str, dict]:
    from quadsweep.dashboards.published import published_rows

    return {r["controller"]: {m: r[m] for m in S.METRICS} for r in published_rows("pidnnnominal")}


def test_selection_rule_admits_the_papers_sac_and_ddpg():
    rows = _published_nominal_rows()
    assert set(rows) == {"pid2", "pid1", "sac", "ddpg", "ppo", "td3"}
    pid2 = rows["pid2"]
    admitted = {name for name, r in rows.items() if name not in ("pid1", "pid2") and RULE.admits(r, pid2)}
    assert admitted == {"sac", "ddpg"}  # ppo and td3 overshoot 8 and 12 points more than PID2
    # the paper's rule (all three OK columns at least PID2's) admits none of its own rows
    assert not any(all(r[k] >= pid2[k] for k in OK) for n, r in rows.items() if n != "pid2")
    candidates = [dict(r, name=n) for n, r in rows.items() if n not in ("pid1", "pid2")]
    best, meets = select_best(candidates, pid2)
    assert meets and best["name"] == "ddpg"  # STL score 98.62 against sac's 97.81


def test_selection_rule_on_constructed_rows():
    pid2 = {S.OK_RISE: 70.0, S.OK_OFFSET: 50.0, S.OK_OVERSHOOT: 100.0, S.CHATTER: 0.1}

    def row(rise, off, ovs, chatter=0.1):
        return {S.OK_RISE: rise, S.OK_OFFSET: off, S.OK_OVERSHOOT: ovs, S.CHATTER: chatter}

    assert RULE.admits(row(70, 50, 95), pid2)  # exactly at PID2 and the margin
    assert not RULE.admits(row(70, 50, 94.99), pid2)
    assert not RULE.admits(row(69.9, 99, 100), pid2)
    assert not RULE.admits(row(99, 49.9, 100), pid2)
    assert RULE.admits(row(99, 99, 99, chatter=0.2), pid2)
    assert not RULE.admits(row(99, 99, 99, chatter=0.21), pid2)  # buys OK points by chattering
    assert RULE.admits(row(99, 99, 99, chatter=None), pid2)  # no chatter known: not judged on it
    assert not RULE.admits(row(99, 99, 99), None)
    # ranked by STL score, not OK rise: (80, 90, 99) beats (99, 60, 96)
    best, meets = select_best([row(99, 60, 96), row(80, 90, 99)], pid2)
    assert meets and best[S.OK_RISE] == 80
    # nothing admitted: the highest STL score, said so
    best, meets = select_best([row(60, 90, 90), row(65, 10, 85)], pid2)
    assert not meets and best[S.OK_RISE] == 60
    assert "at most 5 points below" in SELECTION_RULE


def test_seed_spread_of_each_seeds_selected_checkpoint(tmp_path):
    fake_trial(tmp_path, TrialSpec(algo="pid2"), {(0, "nominal"): (70, 50, 90)})
    ok = {0: [(80, 60, 95), (90, 70, 99)], 1: [(75, 55, 92), (60, 40, 99)], 2: [(99, 99, 99), (95, 90, 91)]}
    for seed, (first, second) in ok.items():
        spec = TrialSpec(algo="td3", layers=(16,), total_steps=200, checkpoints=2, seed=seed)
        fake_trial(tmp_path, spec, {(100, "nominal"): first, (200, "nominal"): second})
    # another recipe with one seed only: no spread
    fake_trial(
        tmp_path, TrialSpec(algo="sac", total_steps=100, checkpoints=1), {(100, "nominal"): (71, 51, 91)}
    )
    ingest(tmp_path)
    report = build_report(tmp_path)
    per_seed = report.tables["selected_per_seed"]
    assert [(r["controller"], r[S.OK_RISE]) for r in per_seed] == [
        ("td3 16 err3 seed 0 @ 200", 90),
        ("td3 16 err3 seed 1 @ 100", 75),
        ("td3 16 err3 seed 2 @ 100", 99),
    ]
    spread = {r["statistic"]: r for r in report.tables["seed_spread"]}
    assert [spread[s][S.OK_RISE] for s in ("median", "min", "max")] == [90, 75, 99]
    assert [spread[s][S.OK_OFFSET] for s in ("median", "min", "max")] == [70, 55, 99]
    assert spread["median"]["controller"].endswith("median of 3 seeds")
    md = render_md(report, {})
    assert "Spread over seeds" in md and "chatter" in md
    # the IQM and its CI are rliable's on the same three values, with the same seeded draws
    from rliable import library, metrics

    point, interval = library.get_interval_estimates(
        {"x": np.array([[90.0], [75.0], [99.0]])},
        lambda m: np.array([metrics.aggregate_iqm(m)]),
        reps=2000,
        random_state=np.random.RandomState(0),
    )
    assert spread["IQM"][S.OK_RISE] == pytest.approx(point["x"][0])
    assert spread["IQM 95% CI low"][S.OK_RISE] == pytest.approx(interval["x"][0, 0])
    assert spread["IQM 95% CI high"][S.OK_RISE] == pytest.approx(interval["x"][1, 0])
    assert build_report(tmp_path).tables["seed_spread"] == report.tables["seed_spread"]  # reproducible


def test_probability_of_improvement_between_recipes_on_the_same_seeds(tmp_path):
    from quadsweep.dashboards.statistics import probability_of_improvement
    from quadsweep.dashboards.tables import probability_table

    assert probability_of_improvement([3.0, 4.0, 5.0], [1.0, 2.0, 2.5]) == 1.0  # dominates
    assert probability_of_improvement([1.0, 2.0, 3.0], [1.0, 2.0, 3.0]) == 0.5  # identical
    fake_trial(tmp_path, TrialSpec(algo="pid2"), {(0, "nominal"): (70, 50, 90)})
    for seed in (0, 1, 2):
        better = TrialSpec(algo="td3", layers=(16,), total_steps=100, checkpoints=1, seed=seed)
        worse = TrialSpec(algo="td3", layers=(8,), total_steps=100, checkpoints=1, seed=seed)
        fake_trial(tmp_path, better, {(100, "nominal"): (95 + seed, 90, 99)})
        fake_trial(tmp_path, worse, {(100, "nominal"): (80 + seed, 60, 99)})
    ingest(tmp_path)
    report = build_report(tmp_path)
    rows = {r["controller"].split(",")[0]: r for r in report.tables["probability_of_improvement"]}
    assert len(rows) == 2
    up = next(r for k, r in rows.items() if k.startswith("P(td3 16 "))
    down = next(r for k, r in rows.items() if k.startswith("P(td3 8 "))
    assert up[S.OK_RISE] == 1.0 and down[S.OK_RISE] == 0.0 and up[S.OK_OVERSHOOT] == 0.5
    assert (
        probability_table(report.tables["selected_per_seed"]) == report.tables["probability_of_improvement"]
    )


@pytest.mark.parametrize(
    ("args", "field"), [(["--ci", "1.5"], "--ci"), (["--bootstrap", "0"], "--bootstrap")]
)
def test_bad_confidence_settings_are_one_line(tmp_path, args, field):
    result = runner.invoke(app, ["report", str(tmp_path), *args])
    assert result.exit_code == 2 and field in result.output and "Traceback" not in result.output


@pytest.fixture()
def real_db(tiny_sweep_db):
    return tiny_sweep_db


def test_html_and_md_reports_carry_figures(real_db, tmp_path):
    html_path = tmp_path / "report.html"
    write_report(real_db, "html", html_path)
    text = html_path.read_text()
    assert text.count("data:image/png;base64,") == 4 and "PIDs and best networks" in text
    md_path = tmp_path / "report.md"
    md = write_report(real_db, "md", md_path)
    figures = sorted((tmp_path / "report_figures").glob("*.png"))
    assert [f.name for f in figures] == ["architectures.png", "profiles.png", "tracking.png", "training.png"]
    assert all(f.stat().st_size > 10_000 for f in figures)
    assert "](report_figures/tracking.png)" in md


def test_hiplot_page_and_data_endpoint(real_db, tmp_path):
    page = tmp_path / "sweep.html"
    result = runner.invoke(app, ["report", str(real_db), "--format", "hiplot", "--out", str(page)])
    assert result.exit_code == 0, result.output
    assert page.stat().st_size > 100_000 and "td3" in page.read_text()
    client = create_app(real_db).test_client()
    data = client.get("/data", query_string={"uri": experiment_uri(real_db)}).get_json()
    rows = data["experiment"]["datapoints"]
    con = duckdb.connect(str(real_db / "sweep.duckdb"), read_only=True)
    (n,) = con.execute("SELECT count(*) FROM evaluations").fetchall()[0]
    con.close()
    assert len(rows) == n == 2 * 2 + 2 * 2
    assert {r["values"]["algo"] for r in rows} == {"pid1", "pid2", "td3"}
    assert data["experiment"]["colorby"] == "stl_score"
    assert client.get("/").status_code == 200


@pytest.mark.parametrize(
    "uri",
    [
        "/etc/passwd",
        "../sweep.duckdb",
        "https://example.com/x.csv",
        "demo",
        "quadsweep:other",
        "sweep.duckdb",
    ],
)
def test_dashboard_refuses_any_other_uri(real_db, uri):
    client = create_app(real_db).test_client()
    response = client.get("/data", query_string={"uri": uri})
    assert response.status_code == 404
    body = response.get_data(as_text=True)
    assert "unknown experiment" in body and "root:" not in body and "datapoints" not in body


def test_report_formats_in_help_are_the_library_formats():
    from typing import get_args

    from quadsweep.cli.report import ReportFormat
    from quadsweep.dashboards.report import FORMATS

    assert get_args(ReportFormat) == FORMATS


def test_report_bad_input(tmp_path):
    result = runner.invoke(app, ["report", str(tmp_path)])
    assert result.exit_code == 2 and "no experiment database" in result.output
    old = tmp_path / "old"
    old.mkdir()
    con = duckdb.connect(str(old / "sweep.duckdb"))
    con.execute("CREATE TABLE meta (key VARCHAR, value VARCHAR)")
    con.execute("INSERT INTO meta VALUES ('schema_version', '0')")
    con.close()
    result = runner.invoke(app, ["report", str(old)])
    assert result.exit_code == 2 and f"schema version 0, expected {S.SCHEMA_VERSION}" in result.output
    empty = tmp_path / "empty"
    (empty / "results").mkdir(parents=True)
    ingest(empty)
    for args in (["report", str(empty)], ["dashboard", str(empty)]):
        result = runner.invoke(app, args)
        assert result.exit_code == 2 and "no evaluations yet" in result.output, args
        assert "Traceback" not in result.output
    result = runner.invoke(app, ["report", str(empty), "--format", "pdf"])
    assert result.exit_code == 2


def test_test_seed_reevaluates_the_selected_checkpoints(real_db):
    stored = build_report(real_db)
    fresh = build_report(real_db, test_seed=123)
    a = stored.tables["pids_and_best_networks"]
    b = fresh.tables["pids_and_best_networks"]
    assert [r["controller"] for r in a] == [r["controller"] for r in b]
    assert [r["ok_rise"] for r in a] != [r["ok_rise"] for r in b]
    assert any("test seed 123" in n for n in fresh.notes)
    assert all(not math.isnan(r["avg_offset"]) for r in b if r["controller"] == "pid2")


def test_recipes_that_differ_only_in_their_reward_have_labels_that_say_so():
    """The reward is part of a recipe's readable label, not only of its hash."""

    def label(**kw) -> str:
        spec = TrialSpec(algo="td3", eval=EVAL, **kw)
        row = {"algo": "td3", "layers": spec.layers_text(), "obs": spec.obs, "train_condition": "nominal"}
        return recipe_label({**row, "spec_json": spec.canonical()})

    paper, shaped, stl = label(), label(overshoot_penalty=2.0), label(reward="stl")
    assert paper.startswith("td3 64x64 err3 [")
    assert shaped.startswith("td3 64x64 err3 overshoot 2 [")
    assert stl.startswith("td3 64x64 err3 reward stl [")
    assert len({paper, shaped, stl}) == 3


def test_a_recipe_trained_under_a_mixture_is_labelled_by_its_members_and_weights():
    """Two mixtures of the same members with other weights read apart, not only by their hash."""

    def label(**kw) -> str:
        spec = TrialSpec.from_dict({"algo": "td3", "obs": "err3+failure", "eval": EVAL, **kw})
        row = {"algo": "td3", "layers": spec.layers_text(), "obs": spec.obs}
        return recipe_label({**row, "train_condition": spec.train_condition, "spec_json": spec.canonical()})

    half = label(train_condition="mixture", train_mixture={"nominal": 0.5, "motor_failure": 0.5})
    quarter = label(train_condition="mixture", train_mixture={"nominal": 0.75, "motor_failure": 0.25})
    assert half.startswith("td3 64x64 err3+failure trained motor_failure 0.5 + nominal 0.5 [")
    assert quarter.startswith("td3 64x64 err3+failure trained motor_failure 0.25 + nominal 0.75 [")
    assert label(train_condition="wind", train_severity=1.5, obs="err3+wind").startswith(
        "td3 64x64 err3+wind trained wind@1.5 ["
    )


@settings(max_examples=25, deadline=None)
@given(
    values=st.lists(st.floats(0, 100, allow_nan=False), min_size=1, max_size=12),
    seed=st.integers(0, 2**31 - 1),
    level=st.sampled_from([0.9, 0.95, 0.99]),
)
def test_the_vectorised_iqm_interval_is_rliables_to_the_bit(values, seed, level):
    from quadsweep.dashboards.statistics import Bootstrap, iqm_ci, iqm_ci_reference

    boot = Bootstrap(level, 300, seed)
    assert iqm_ci(values, boot) == iqm_ci_reference(values, boot)


@settings(deadline=None)
@given(
    values=st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=1, max_size=40),
    rows=st.integers(1, 5),
)
def test_the_interquartile_mean_is_scipys_trim_mean_to_the_bit(values, rows):
    from scipy import stats

    from quadsweep.dashboards.statistics import interquartile_mean

    a = np.tile(np.asarray(values), (rows, 1)) * np.arange(1, rows + 1)[:, None]
    assert np.array_equal(interquartile_mean(a, axis=1), stats.trim_mean(a, 0.25, axis=1))
    assert interquartile_mean(a[0]) == stats.trim_mean(a[0], 0.25)


def test_the_iqm_interval_depends_on_its_seed_alone():
    from quadsweep.dashboards.statistics import Bootstrap, iqm_ci

    values, boot = [1.0, 2.0, 5.0, 3.0, 9.0], Bootstrap(0.95, 500, 0)
    first = iqm_ci(values, boot)
    np.random.seed(123)  # rliable's own call draws from this global generator; ours does not
    np.random.random(17)
    assert iqm_ci(values, boot) == first
    assert iqm_ci(values, Bootstrap(0.95, 500, 1)) != first
