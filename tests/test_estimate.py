"""The dry run's ASHA pricing (quadsweep.sweep.estimate): the model of ASHA's promotions against cases
solved by hand, and the expected bill composed from it as documented."""

from __future__ import annotations

from datetime import datetime

import pyarrow as pa
import pytest

from quadsweep.pipeline.clock import TrainTime
from quadsweep.pipeline.trial_state import trial_row
from quadsweep.store import results as R
from quadsweep.store.atomic import write_parquet
from quadsweep.store.outdir import OutDir
from quadsweep.sweep.estimate import asha_expected_share, estimate, estimate_lines
from quadsweep.sweep.grid import GridError, parse_grid


def test_one_trial_or_no_rung_trains_everything():
    assert asha_expected_share(1, 1, 2, 10) == 1.0  # the first trial at a rung is its own quantile
    assert asha_expected_share(50, 10, 2, 10) == 1.0  # grace at the last checkpoint: no rung


@pytest.mark.parametrize("checkpoints", [4, 10])
def test_two_trials_one_rung_by_hand(checkpoints):
    """Reduction 2, grace 1: rungs 1, 2, 4, ... below the last checkpoint. The first trial
    passes every rung (its own quantile); the second passes rung 1 when its score is at least
    the median of the two, i.e. when it is the better one (probability 1/2), and then every
    later rung too (the same two scores)."""
    rungs = [r for r in (1, 2, 4, 8) if r < checkpoints]
    # second trial: stops at the first rung with probability 1/2, else reaches the end
    expected = (checkpoints + 0.5 * rungs[0] + 0.5 * checkpoints) / (2 * checkpoints)
    assert asha_expected_share(2, 1, 2, checkpoints, samples=40_000) == pytest.approx(expected, abs=0.01)


@pytest.mark.parametrize("checkpoints", [4, 10])
def test_a_trial_after_a_replayed_one_by_hand(checkpoints):
    """A re-run replays a done trial to the scheduler first: the one trial left is the second
    arrival of the two-trial case above, at rung 1 with probability 1/2 or else to the end."""
    rungs = [r for r in (1, 2, 4, 8) if r < checkpoints]
    expected = (0.5 * rungs[0] + 0.5 * checkpoints) / checkpoints
    share = asha_expected_share(1, 1, 2, checkpoints, samples=40_000, prior=1)
    assert share == pytest.approx(expected, abs=0.01)
    # filled rungs let fewer through than empty ones
    assert asha_expected_share(276, 1, 4, 16, prior=44) < asha_expected_share(276, 1, 4, 16)


def test_the_model_reproduces_the_pruning_benchmarks_replay():
    # bench/pruning.py's grid: 16 trials, grace 1, reduction 4, 18 checkpoints; its 200-order
    # replay of real learning curves measured a median share of 0.305 (README)
    assert asha_expected_share(16, 1, 4, 18) == pytest.approx(0.305, abs=0.02)
    assert asha_expected_share(16, 1, 4, 18) == asha_expected_share(16, 1, 4, 18)  # seeded


def test_the_dry_run_prices_asha_as_documented(tmp_path):
    data = {
        "name": "asha",
        "axes": {"algo": ["td3"], "layers": [[8]], "seed": list(range(6))},
        "total_steps": 3000,
        "checkpoints": 6,
        "eval": {"queries": 2, "horizon_s": 2.0},
        "baselines": ["pid2"],
        "tune": {"scheduler": "asha", "grace_period": 1, "reduction_factor": 2},
        "resources": {"workers": 2, "cpus_per_trial": 1},
    }
    grid = parse_grid(data)
    out = tmp_path / "out"
    # a finished trial of another grid gives the history its rate: its last checkpoint's
    # 3000 steps on 5 CPU-seconds, 600 steps per CPU-second (its wall rate is not used)
    done = parse_grid({**data, "name": "other", "tune": {}, "axes": {**data["axes"], "seed": [99]}}).trials[0]
    now = datetime(2026, 1, 1)
    R.write_trial(out, trial_row(done, "completed", "", now, now, TrainTime(9.0, 5.0), 333.0, 1))
    evaluations = {"checkpoint_step": [1500, 3000], "simulate_s": [0.25, 0.5], "stl_s": [0.05, 0.1]}
    write_parquet(pa.table(evaluations), OutDir(out).metric_file(done.trial_id, "evaluations", 3000))
    est = estimate(grid, out)
    assert est.rates[("td3", "sb3")][0] == 600.0
    assert est.eval_s[0] == pytest.approx(0.45)  # the median of 0.3 and 0.6
    share = asha_expected_share(6, 1, 2, 6)
    learned_s = 6 * (3000 / 600.0 + 6 * est.eval_s[0])
    pid_s = 1 * est.eval_s[0]
    assert est.cpu_hours == pytest.approx((learned_s + pid_s) / 3600)
    assert est.asha_share == share
    assert est.expected_cpu_hours == pytest.approx((learned_s * share + pid_s) / 3600)
    text = "\n".join(estimate_lines(grid, est))
    assert (
        "an upper bound" in text and f"expected under ASHA: {est.expected_cpu_hours:,.2f} CPU-hours" in text
    )
    assert "assumed" in text and "measured" in text


def test_paper_fast_is_the_papers_grid_with_one_scheduler_over_every_budget():
    from pathlib import Path

    from quadsweep.sweep.grid import load_grid
    from quadsweep.sweep.orchestrate import CLOCK, make_scheduler, tune_metrics

    root = Path(__file__).resolve().parents[1] / "grids"
    paper, fast = load_grid(root / "paper.yaml"), load_grid(root / "paper-fast.yaml")

    def point(t):
        return (t.algo, t.layers, t.obs, t.train_condition, t.seed)

    assert len(fast.trials) == len(paper.trials) == 320
    assert sorted(map(point, fast.trials)) == sorted(map(point, paper.trials))
    assert {t.algo: t.total_steps for t in fast.trials} == {
        "td3": 240000,
        "ddpg": 240000,
        "sac": 192000,
        "ppo": 640000,
    }
    assert fast.tune.scheduler == "asha" and {t.backend for t in fast.trials} == {"sbx"}
    # the measured choices (docs/bill.md): a falling learning rate for the nominal SAC, TD3 and
    # PPO trials, and TD3's overshoot penalty of 1.5 beside it
    linear = {(t.algo, t.train_condition) for t in fast.trials if t.lr_schedule == "linear"}
    assert linear == {("sac", "nominal"), ("td3", "nominal"), ("ppo", "nominal")}
    assert {t.overshoot_penalty for t in fast.trials if t.algo == "td3"} == {1.5}
    # ASHA's clock is the checkpoint's number: PPO's 4th checkpoint and SAC's meet at rung 4
    scheduler = make_scheduler(fast.tune, fast.trials[0].checkpoints)
    assert scheduler._time_attr == CLOCK and scheduler._max_t == 16
    for algo in ("ppo", "sac"):
        spec = next(t for t in fast.trials if t.algo == algo)
        row = {"stl_score": 50.0}
        assert tune_metrics(spec, 4 * spec.checkpoint_every, {"nominal": row}, 0.0, {})[CLOCK] == 4


def test_brackets_give_each_group_a_scheduler_of_its_own_and_are_priced_so(tmp_path):
    from quadsweep.sweep.orchestrate import _tune_runs

    data = {
        "name": "brackets",
        "axes": {"algo": ["td3", "sac"], "layers": [[8]], "seed": list(range(3))},
        "total_steps": 3000,
        "checkpoints": 6,
        "eval": {"queries": 2, "horizon_s": 2.0},
        "baselines": ["pid2"],
        "tune": {"scheduler": "asha", "grace_period": 1, "reduction_factor": 2, "brackets": ["algo"]},
        "resources": {"workers": 2, "cpus_per_trial": 1},
    }
    grid = parse_grid(data)
    assert grid.tune.study != parse_grid({**data, "tune": {**data["tune"], "brackets": []}}).tune.study
    runs = _tune_runs(grid, list(grid.all_trials))
    members = [[t["algo"] for t in trials["grid_search"]] for trials, _, _ in runs]
    assert sorted(map(sorted, members)) == [["pid2", "sac", "sac", "sac"], ["td3", "td3", "td3"]] or sorted(
        map(sorted, members)
    ) == [["pid2", "td3", "td3", "td3"], ["sac", "sac", "sac"]]
    assert members[0][0] == "pid2"  # the baselines go with the first bracket
    out = tmp_path / "out"
    now = datetime(2026, 1, 1)
    for algo in ("td3", "sac"):  # rates from the history: 600 steps per CPU-second each
        done = parse_grid(
            {**data, "name": "other", "tune": {}, "axes": {**data["axes"], "algo": [algo], "seed": [99]}}
        )
        spec = done.trials[0]
        R.write_trial(out, trial_row(spec, "completed", "", now, now, TrainTime(5.0, 5.0), 600.0, 1))
        write_parquet(
            pa.table({"checkpoint_step": [3000], "simulate_s": [0.5], "stl_s": [0.1]}),
            OutDir(out).metric_file(spec.trial_id, "evaluations", 3000),
        )
    est = estimate(grid, out)
    per_trial = 3000 / 600.0 + 6 * 0.6
    share = asha_expected_share(3, 1, 2, 6)  # each bracket: three trials, its own rungs
    assert est.expected_cpu_hours == pytest.approx((6 * per_trial * share + 0.6) / 3600)
    assert share > asha_expected_share(6, 1, 2, 6)  # two brackets of 3 let more through than one of 6
    with pytest.raises(GridError, match=r"^tune.brackets: needs a scheduler"):
        parse_grid({**data, "tune": {"brackets": ["algo"]}})


def test_a_kept_rate_is_keyed_by_the_work_and_prices_the_dry_run_exactly(tmp_path, monkeypatch):
    from dataclasses import replace

    from quadsweep.sweep import machine_rates

    monkeypatch.setenv("QUADSWEEP_CACHE_DIR", str(tmp_path / "cache"))
    data = {
        "name": "kept",
        "axes": {"algo": ["td3"], "layers": [[8]], "seed": [0, 1]},
        "total_steps": 3000,
        "checkpoints": 3,
        "eval": {"queries": 2, "horizon_s": 2.0},
    }
    grid = parse_grid(data)
    spec = grid.trials[0]
    key = machine_rates.training_key(spec)
    # the same work whatever its seed, budget (past a short trial's) or judging; another
    # network, algorithm, backend or hyperparameter is other work
    long = machine_rates.training_key(replace(spec, total_steps=12_000))
    assert long == machine_rates.training_key(replace(spec, seed=7, total_steps=900_000, checkpoints=1))
    assert key != long  # a short trial's rate is timed on windows that fit in it: its budget counts
    assert key == machine_rates.training_key(replace(spec, seed=7, checkpoints=1))
    assert key == machine_rates.training_key(grid.trials[1])
    for other in (
        replace(spec, layers=(16,)),
        replace(spec, algo="sac"),
        replace(spec, backend="sbx"),
        replace(spec, hyperparams={"batch_size": 64}),
    ):
        assert machine_rates.training_key(other) != key
    # a step of another cost (the same numbers, so the same trial ids) is measured again
    for version in ("SBX_STEP_COST", "RATE_METHOD"):  # a cheaper step, or another way of timing it
        was = getattr(machine_rates, version)
        monkeypatch.setattr(machine_rates, version, was + 1)
        assert machine_rates.training_key(spec) != key
        monkeypatch.setattr(machine_rates, version, was)
    assert machine_rates.evaluation_key(spec) != key
    machine_rates.keep(key, 600.0, "measured here on 8")
    machine_rates.keep(machine_rates.startup_key(spec), 2.0, "a trial's start-up")
    machine_rates.keep(machine_rates.evaluation_key(spec), 0.5, "a network's evaluation timed here")
    est = estimate(grid, tmp_path / "out")
    assert est.rates[("td3", "sb3")][0] == 600.0 and "kept" in est.rates[("td3", "sb3")][1]
    assert est.eval_s[0] == 0.5
    assert est.cpu_hours == pytest.approx(2 * (2.0 + 3000 / 600.0 + 3 * 0.5) / 3600)
    assert not (tmp_path / "out").exists()
    # an unreadable cache is measured again, not an error
    machine_rates.cache_file().write_text("{not json")
    assert machine_rates.kept(key) is None


def test_a_rate_is_measured_with_every_thread_on_one_cpu_and_the_binding_given_back():
    import os
    import threading

    from quadsweep.sweep.cpus import on_one_cpu

    allowed = os.sched_getaffinity(0)
    if len(allowed) < 2:
        pytest.skip("one CPU: nothing to bind")
    seen: dict[str, set[int]] = {}
    started = threading.Event()
    before = threading.Thread(target=lambda: (started.wait(), seen.update(old=os.sched_getaffinity(0))))
    before.start()  # a pool thread that exists before the binding, as JAX's do
    with on_one_cpu():
        seen["main"] = os.sched_getaffinity(0)
        started.set()
        before.join()
        inside = threading.Thread(target=lambda: seen.update(new=os.sched_getaffinity(0)))
        inside.start()
        inside.join()
    assert seen == {"main": {min(allowed)}, "old": {min(allowed)}, "new": {min(allowed)}}
    assert os.sched_getaffinity(0) == allowed


def test_each_network_is_priced_between_the_smallest_and_largest_and_pays_its_start_up(tmp_path, monkeypatch):
    """Training cost per step is linear in the network's size between the two measured, and
    ASHA saves none of a trial's start-up."""
    from quadsweep.sweep import machine_rates
    from quadsweep.sweep.estimate import network_size

    monkeypatch.setenv("QUADSWEEP_CACHE_DIR", str(tmp_path / "cache"))
    data = {
        "name": "sizes",
        "axes": {"algo": ["td3"], "layers": [[8], [32, 32], [64, 64]], "seed": [0]},
        "total_steps": 3000,
        "checkpoints": 4,
        "eval": {"queries": 2, "horizon_s": 2.0},
        "tune": {"scheduler": "asha", "grace_period": 1, "reduction_factor": 2},
    }
    grid = parse_grid(data)
    small, middle, large = sorted(grid.trials, key=network_size)
    assert network_size(small) < network_size(middle) < network_size(large)
    for spec, rate in ((small, 1500.0), (large, 500.0)):
        machine_rates.keep(machine_rates.training_key(spec), rate, "measured")
        machine_rates.keep(machine_rates.startup_key(spec), 4.0, "a trial's start-up")
    machine_rates.keep(machine_rates.evaluation_key(large), 0.0, "an evaluation")
    est = estimate(grid, tmp_path / "out")
    c0, c1 = 1 / 1500.0, 1 / 500.0
    c = c0 + (c1 - c0) * (network_size(middle) - network_size(small)) / (
        network_size(large) - network_size(small)
    )
    training = [3000 * c0, 3000 * c, 3000 * c1]
    assert est.cpu_hours == pytest.approx((3 * 4.0 + sum(training)) / 3600)
    share = asha_expected_share(3, 1, 2, 4)
    assert est.expected_cpu_hours == pytest.approx((3 * 4.0 + share * sum(training)) / 3600)
    assert (
        "1,500 on 8" in est.rate_notes[("td3", "sb3")]
        and "4.0 CPU-s of start-up" in est.rate_notes[("td3", "sb3")]
    )


def test_a_short_trial_is_timed_on_windows_that_fit_in_it():
    from quadsweep.sweep.estimate import WINDOWS, measurement_windows

    assert measurement_windows(240_000, 100) == (10_000, 1000)  # a real trial: after 10,000 steps
    assert measurement_windows(45_000, 100) == (4490, 1000)  # a tenth of a shorter one
    assert measurement_windows(10_000, 100) == (990, 1000)
    assert measurement_windows(10_000, 100, rollout=2048) == (2049, 2048)  # PPO: whole rollouts
    for total, start in ((1000, 100), (3000, 100), (600, 50), (3400, 100)):
        warmup, steps = measurement_windows(total, start)
        assert start + warmup + WINDOWS * steps <= total  # the measurement fits in the trial
        assert steps >= 100 and warmup >= 1

