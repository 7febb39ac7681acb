"""Falsification (pipeline.falsify, sweep falsify) and cross-axis coupling (pipeline.coupling):
the clause margins against the reference evaluator, the search space against the samplers,
each optimizer on worst cases known by construction, exact replays, and bad input."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadsweep.env.controllers import ControlInput
from quadsweep.env.disturbances import GUST_SHAPES, gust_unit_dims, gusts_from_unit
from quadsweep.env.params import CMD_LIMITS
from quadsweep.env.pid import make_controller
from quadsweep.env.queries import (
    INTEGRAL_LIMIT,
    axis_breakpoints_from_unit,
    get_query_class,
    on_control_grid,
    sample_axis_breakpoints,
    unit_dims,
)
from quadsweep.pipeline.coupling import coupling_metrics, pair_responses, probe_queries
from quadsweep.pipeline.evaluate import evaluate_once
from quadsweep.pipeline.falsify import (
    CmaSearch,
    RandomSearch,
    decode,
    falsify,
    judge,
    objective_of,
    search_space,
)
from quadsweep.pipeline.worst_case_file import read_worst_case, worst_case_dict, write_worst_case
from quadsweep.stl.observers import plateau_margins, plateau_margins_reference

SWEEP = [sys.executable, "-m", "quadsweep"]
EASY = get_query_class("easy")


class RateP:
    """A proportional rate controller (PID2's altitude loop for thrust), diagonal unless
    ``cross`` feeds roll's error into the pitch command; with ``threshold``, it stops
    commanding roll whenever the roll query exceeds it in size (a fault known by construction)."""

    def __init__(self, gain=(3000.0, 3000.0, 9000.0), cross: float = 0.0, threshold: float | None = None):
        self.gain, self.cross, self.threshold = np.asarray(gain), cross, threshold
        self.pid = make_controller("pid2")

    def reset(self, n: int) -> None:
        self.pid.reset(n)

    def __call__(self, inp: ControlInput) -> np.ndarray:
        cmd = np.array(self.pid(inp), dtype=np.float64)
        e = inp.query - inp.state[:, 7:10]
        moments = self.gain * e
        moments[:, 1] += self.cross * self.gain[1] * e[:, 0]
        cmd[:, 1:] = np.clip(moments, -np.asarray(CMD_LIMITS), np.asarray(CMD_LIMITS))
        if self.threshold is not None:
            cmd[np.abs(inp.query[:, 0]) > self.threshold, 1] = 0.0
        return cmd


# --- the clause margins -------------------------------------------------------------------


@st.composite
def step_traces(draw):
    """Short traces of piecewise-constant queries (steps of any size, tiny ones included) and
    rates that follow them with noise: plateaus, violations and near misses alike."""
    n = draw(st.integers(60, 110))
    t = 0.01 * np.arange(n)
    levels = draw(st.lists(st.floats(-0.3, 0.3), min_size=2, max_size=5))
    cuts = sorted(draw(st.lists(st.integers(1, n - 1), min_size=len(levels) - 1, max_size=len(levels) - 1)))
    q = np.empty(n)
    for lo, hi, v in zip([0, *cuts], [*cuts, n], levels, strict=True):
        q[lo:hi] = v
    lag = draw(st.floats(0.0, 1.0))
    noise = np.asarray(draw(st.lists(st.floats(-0.05, 0.05), min_size=n, max_size=n)))
    x = np.empty(n)
    x[0] = q[0] * lag
    for i in range(1, n):
        x[i] = x[i - 1] + (1 - lag) * (q[i] - x[i - 1])
    x += noise * draw(st.floats(0, 1))
    rates = np.stack([x, -x, 0.5 * x], axis=-1)[None]
    queries = np.stack([q, -q, 0.5 * q], axis=-1)[None]
    return t, rates, queries


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(step_traces())
def test_clause_margins_equal_the_reference_evaluator(trace):
    t, rates, queries = trace
    fast = plateau_margins(t, rates, queries)
    ref = plateau_margins_reference(t, rates, queries)
    assert np.array_equal(np.isinf(fast), np.isinf(ref))
    finite = np.isfinite(ref)
    assert np.allclose(fast[finite], ref[finite], atol=1e-12, rtol=0)


def test_margins_are_negative_where_the_observers_count_violations():
    ev = evaluate_once(make_controller("pid2"), 12, "nominal", "paper")
    tr = ev.trace
    margins = plateau_margins(tr.t, np.stack([tr.p, tr.q, tr.r], axis=-1), tr.query).reshape(-1, 3)
    e = ev.episodes
    assert np.array_equal(margins[:, 0] < 0, e["overshoot_violations"] > 0)
    assert np.array_equal(margins[:, 1] < 0, e["offset_violations"] > 0)
    assert np.array_equal(margins[:, 2] < 0, e["rising_not_reached"] > 0)
    assert (margins[:, 1] < 0).any()  # PID2 misses offsets: the comparison is not vacuous


# --- the search space ---------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31), min_step=st.sampled_from([0.0, 0.05, 0.1]))
def test_every_point_is_a_query_the_sampler_could_draw(seed, min_step):
    u = np.random.default_rng(seed).random(unit_dims(EASY, 20.0))
    bp = axis_breakpoints_from_unit(u, EASY, 20.0, min_step)
    lo, hi = EASY.amplitude
    assert bp.times[0] == 0 and np.all(np.diff(bp.times) >= EASY.duration[0] - 1e-12)
    assert np.all(np.diff(bp.times) <= EASY.duration[1] + 1e-12) and bp.times[-1] < 20.0
    assert np.all((bp.values >= lo - 1e-12) & (bp.values <= hi + 1e-12))
    steps = np.abs(np.diff(bp.values))
    assert np.all(steps <= EASY.max_step + 1e-12)
    durations = np.diff(np.append(bp.times, 20.0 + EASY.duration[1]))[:-1]
    assert np.all(np.abs(np.cumsum(durations * bp.values[1:])) <= INTEGRAL_LIMIT + 1e-9)
    assert np.mean(steps >= min_step - 1e-12) > 0.9  # the farthest-allowed fallback is rare


def test_every_sampled_query_is_a_point():
    rng = np.random.default_rng(3)
    lo, hi = EASY.amplitude
    for _ in range(20):
        bp = sample_axis_breakpoints(rng, EASY, 20.0)
        u = np.full(unit_dims(EASY, 20.0), 0.5)
        u[0] = (bp.values[0] - lo) / (hi - lo)
        integral = 0.0
        for i, (d, a) in enumerate(zip(np.diff(np.append(bp.times, 20.0)), bp.values[1:], strict=False)):
            prev = bp.values[i]
            low = max(lo, prev - EASY.max_step, (-INTEGRAL_LIMIT - integral) / d)
            high = min(hi, prev + EASY.max_step, (INTEGRAL_LIMIT - integral) / d)
            u[2 * i + 1] = (d - EASY.duration[0]) / (EASY.duration[1] - EASY.duration[0])
            u[2 * i + 2] = (a - low) / (high - low)
            integral += d * a
        u[2 * (bp.times.size - 1) + 1] = 1.0  # the longest last plateau: the sampler's ended past 20 s
        back = axis_breakpoints_from_unit(u, EASY, 20.0)
        np.testing.assert_allclose(back.times[: bp.times.size], bp.times, atol=1e-12)
        np.testing.assert_allclose(back.values[: bp.values.size], bp.values, atol=1e-12)
        assert np.allclose(on_control_grid(back, 20.0), on_control_grid(bp, 20.0))


@pytest.mark.parametrize("sampler", sorted(GUST_SHAPES))
def test_searched_gusts_stay_in_the_samplers_support(sampler):
    shape = GUST_SHAPES[sampler]
    for seed in range(20):
        u = np.random.default_rng(seed).random(gust_unit_dims(sampler, 20.0))
        g = gusts_from_unit(u, sampler, 20.0, 3.0)
        assert g.starts.size and g.starts[-1] >= 20.0 - shape.rest_s[1] - shape.length_s[1]
        rests = np.diff(np.concatenate([[0.0], g.starts])) - np.concatenate([[0.0], g.lengths[:-1]])
        assert np.all((rests >= shape.rest_s[0] - 1e-12) & (rests <= shape.rest_s[1] + 1e-12))
        assert np.all((g.lengths >= shape.length_s[0]) & (g.lengths <= shape.length_s[1]))
        assert np.all((g.peaks >= 3.0 * shape.peak_fraction[0]) & (g.peaks <= 3.0 * shape.peak_fraction[1]))
        assert np.allclose(np.linalg.norm(g.directions, axis=1), 1.0)


# --- the optimizers -----------------------------------------------------------------------


@pytest.mark.parametrize("make", [RandomSearch, CmaSearch])
def test_each_optimizer_descends_a_known_bowl(make):
    """The ask-and-tell loop on a bowl whose minimum is known: CMA-ES lands on it (its random
    quarter alone reaches about 0.02), random search at the distance that 2,000 uniform draws
    in 6 dimensions reach."""
    target = np.array([0.2, 0.8, 0.5, 0.3, 0.9, 0.1])
    opt, best, used = make(6, 0), math.inf, 0
    while used < 2000:
        points = opt.ask(2000 - used)
        values = ((points - target) ** 2).sum(axis=1)
        opt.tell(points, values)
        best, used = min(best, float(values.min())), used + len(points)
    assert best < (1e-3 if make is CmaSearch else 0.05)


@pytest.mark.parametrize("optimizer", ["random", "cma"])
def test_each_optimizer_finds_a_fault_known_by_construction(optimizer):
    """RateP tracks every searched query within about 0.01 rad/s of the spec's bounds; with a
    fault above a roll amplitude of 0.17 (the top 7% of the class's range) it stops commanding
    roll there, so the worst cases are roll plateaus beyond the threshold, violated by far."""
    space = search_space("easy")
    healthy = falsify(RateP(), space, 300, optimizer, seed=1)
    faulty = falsify(RateP(threshold=0.17), space, 300, optimizer, seed=1)
    assert healthy.worst_value > -0.02
    assert faulty.worst_value < -0.05 and faulty.worst_axis == 0
    roll = faulty.worst.breakpoints[0].values
    assert np.abs(roll).max() > 0.17


def test_a_search_is_deterministic_for_its_seed():
    space = search_space("easy", "wind")
    a = falsify(make_controller("pid2"), space, 120, "cma", seed=4)
    b = falsify(make_controller("pid2"), space, 120, "cma", seed=4)
    assert a.worst_value == b.worst_value and np.array_equal(a.worst_point, b.worst_point)
    assert np.array_equal(a.best_so_far, b.best_so_far) and a.violating == b.violating


@pytest.mark.parametrize("condition", ["nominal", "motor_failure", "wind"])
def test_a_worst_case_file_replays_to_the_same_robustness(tmp_path, condition):
    space = search_space("easy", condition)
    res = falsify(make_controller("pid2"), space, 100, "random", seed=0)
    path = tmp_path / "worst.json"
    write_worst_case(path, worst_case_dict(space, res.worst, robustness=res.worst_value))
    again_space, again = read_worst_case(path)
    assert again_space == space
    replayed = judge(make_controller("pid2"), again_space, [again])
    assert abs(objective_of(replayed.margins, "all")[0] - res.worst_value) <= 1e-9
    out = subprocess.run(
        [*SWEEP, "evaluate", "--controller", "pid2", "--query-file", str(path), "--json"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert abs(json.loads(out.stdout)["robustness"] - res.worst_value) <= 1e-9


def test_the_cli_writes_a_worst_case_that_replays(tmp_path):
    out = subprocess.run(
        [*SWEEP, "falsify", "--controller", "pid2", "--condition", "wind", "--budget", "150", "--seed", "1",
         "--out", str(tmp_path), "--json"],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    found = json.loads(out.stdout)
    assert found["tried"] == 150 and 0 <= found["violating"] <= 150 and found["robustness"] < 0
    assert (tmp_path / "worst_case.png").stat().st_size > 10_000
    worst = str(tmp_path / "worst_case.json")
    again = subprocess.run(
        [*SWEEP, "evaluate", "--controller", "pid2", "--query-file", worst, "--json"],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    assert abs(json.loads(again.stdout)["robustness"] - found["robustness"]) <= 1e-9


@pytest.mark.parametrize(
    ("args", "field"),
    [
        (["--budget", "0"], "budget"),
        (["--optimizer", "annealing"], "optimizer"),
        (["--amplitude", "-0.5,0.2"], "amplitude"),
        (["--duration", "0.1,0.8"], "duration"),
        (["--severity", "2"], "severity"),
        (["--objective", "speed"], "objective"),
        (["--min-step", "0.5"], "min_step"),
    ],
)
def test_bad_search_input_is_one_line_naming_the_field(tmp_path, args, field):
    out = subprocess.run(
        [*SWEEP, "falsify", "--controller", "pid2", "--out", str(tmp_path), *args],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and field in out.stderr


@pytest.mark.parametrize(
    ("data", "field"),
    [
        ({"query": {"p": {"times": [0, 1], "values": [0.1]}}}, "query.p.values"),
        ({"query": {"p": {"times": [0], "values": [0.1]}}}, "query.q"),
        (
            {"query": {a: {"times": [0.0], "values": [0.1]} for a in "pqr"}, "initial_state": [0.0] * 9},
            "initial_state",
        ),
        ({"query": {a: {"times": [0.0, 30.0], "values": [0.1, 0.2]} for a in "pqr"}}, "query.p.times"),
    ],
)
def test_a_query_file_of_the_wrong_shape_is_one_line_naming_the_field(tmp_path, data, field):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    out = subprocess.run(
        [*SWEEP, "evaluate", "--controller", "pid2", "--query-file", str(path)],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and field in out.stderr


def test_a_candidate_of_the_wrong_size_is_refused():
    with pytest.raises(ValueError, match="candidate"):
        decode(search_space(), np.zeros(3))


# --- cross-axis coupling ------------------------------------------------------------------


def test_coupling_is_zero_for_a_decoupled_controller_and_positive_for_a_coupled_one():
    for decoupled in (RateP(), make_controller("pid2"), make_controller("pid1")):
        m = coupling_metrics(decoupled)
        assert m["xcouple_max"] <= 1e-9 and m["xcouple_mean"] <= 1e-9
    coupled = pair_responses(RateP(cross=0.3))
    assert coupled[0, 1] > 0.05  # roll's error drives pitch
    assert coupled[1, 0] <= 1e-9 and coupled[2, 0] <= 1e-9  # and nothing drives roll
    assert coupling_metrics(RateP(cross=0.3))["xcouple_max"] == pytest.approx(coupled.max())


def test_the_probe_steps_one_axis_at_a_time():
    probes = probe_queries(0.2)
    for a in range(3):
        others = [b for b in range(3) if b != a]
        assert np.all(probes[a][:, others] == 0) and set(np.round(probes[a][:, a], 9)) == {0.0, 0.2, -0.2}


# --- falsification in a sweep -------------------------------------------------------------


def test_the_admitted_checkpoints_are_the_ones_the_report_rule_admits():
    from quadsweep.pipeline.selection import RULE
    from quadsweep.pipeline.trial import admitted
    from quadsweep.store import schema as S

    pid2 = {S.OK_RISE: 72.0, S.OK_OFFSET: 61.0, S.OK_OVERSHOOT: 100.0, S.CHATTER: 0.085}

    def row(rise, offset, overshoot, chatter=0.08):
        return {
            S.OK_RISE: rise,
            S.OK_OFFSET: offset,
            S.OK_OVERSHOOT: overshoot,
            S.CHATTER: chatter,
            S.SEVERITY: 0.0,
        }

    stored = [
        (1000, {"nominal": row(70, 90, 99)}),  # below PID2's OK rise
        (2000, {"nominal": row(98, 99, 96)}),  # admitted: within 5 of its OK overshoot
        (3000, {"nominal": row(98, 99, 94)}),  # too far below its OK overshoot
        (4000, {"nominal": row(99, 99, 99, chatter=0.2)}),  # chatters more than twice as much
        (5000, {"wind": row(99, 99, 99)}),  # another condition
    ]
    assert [s for s, _ in admitted(stored, "nominal", pid2, False, RULE)] == [2000]
    assert [s for s, _ in admitted(stored, "nominal", None, True, RULE)] == [1000, 2000, 3000, 4000]


@pytest.mark.ray
def test_a_sweep_with_eval_falsify_stores_and_reports_the_worst_cases(tmp_path):
    grid = tmp_path / "grid.yaml"
    grid.write_text(
        "name: falsify\n"
        "axes: {algo: [td3], layers: [[8]], seed: [0]}\n"
        "total_steps: 400\ncheckpoints: 2\n"
        "hyperparams: {td3: {learning_starts: 100, batch_size: 32}}\n"
        "eval: {queries: 4, horizon_s: 4.0, test_conditions: [nominal, wind],\n"
        "       falsify: {budget: 60, optimizer: cma}}\n"
        "baselines: [pid2]\nresources: {workers: 1, cpus_per_trial: 1}\n"
    )
    out = tmp_path / "out"
    subprocess.run([*SWEEP, "run", str(grid), "--out", str(out)], check=True, capture_output=True, text=True)
    import duckdb

    con = duckdb.connect(str(out / "sweep.duckdb"), read_only=True)
    rows = con.execute(
        "SELECT t.algo, f.test_condition, f.tried, f.worst_robustness, f.worst_case_json "
        "FROM falsification f JOIN trials t USING (trial_id) ORDER BY f.test_condition"
    ).fetchall()
    coupling = con.execute(
        "SELECT t.algo, e.xcouple_max FROM evaluations e JOIN trials t USING (trial_id)"
    ).fetchall()
    con.close()
    # PID2 under both conditions; the 400-step TD3 is not admitted against PID2, so not searched
    assert [(r[0], r[1], r[2]) for r in rows] == [("pid2", "nominal", 60), ("pid2", "wind", 60)]
    assert all(r[3] < 0 for r in rows)  # PID2 violates offsets under both
    assert all(x <= 1e-9 for algo, x in coupling if algo == "pid2")
    assert any(x > 1e-6 for algo, x in coupling if algo == "td3")
    replay = tmp_path / "worst.json"
    replay.write_text(rows[1][4])
    again = subprocess.run(
        [*SWEEP, "evaluate", "--controller", "pid2", "--query-file", str(replay), "--json"],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    assert abs(json.loads(again.stdout)["robustness"] - rows[1][3]) <= 1e-9
    report = subprocess.run(
        [*SWEEP, "report", str(out), "--format", "md", "--out", str(tmp_path / "r.md")],
        check=True, capture_output=True, text=True,
    )  # fmt: skip
    text = (tmp_path / "r.md").read_text()
    assert report.returncode == 0 and "worst rob. (rad/s)" in text and "Worst case: pid2 under wind" in text


def test_eval_falsify_is_checked_and_leaves_other_trial_ids_alone():
    from quadsweep.pipeline.spec import EvalSpec, TrialSpec

    plain = TrialSpec(algo="td3", eval=EvalSpec())
    assert "falsify" not in plain.canonical()
    searched = TrialSpec(algo="td3", eval=EvalSpec(falsify={"budget": 100}))
    assert searched.trial_id != plain.trial_id
    bad_fields = {"budget": 0, "optimizer": "x", "objective": "x", "budgets": 1}
    for name, value in bad_fields.items():
        with pytest.raises(ValueError, match=f"eval.falsify.{name}"):
            EvalSpec(falsify={name: value})


def test_result_files_without_the_coupling_columns_still_ingest(tmp_path, tiny_sweep_db):
    import shutil

    import pyarrow.parquet as pq

    from quadsweep.store.database import ingest, read_rows

    out = tmp_path / "old"
    shutil.copytree(tiny_sweep_db / "results", out / "results")
    paths = list((out / "results").glob("*/evaluations_*.parquet")) + list(
        (out / "results").glob("*/evaluations.parquet")
    )
    assert paths
    for path in paths:
        table = pq.read_table(path)
        pq.write_table(table.drop_columns(["xcouple_max", "xcouple_mean"]), path)  # as schema 5 wrote them
    summary = ingest(out)
    rows = read_rows(out, "SELECT xcouple_max FROM evaluations")
    assert summary.evaluations == len(rows) > 0 and all(r["xcouple_max"] is None for r in rows)
