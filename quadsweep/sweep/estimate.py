"""What a sweep will cost before it runs (``sweep run --dry-run``): its trials by state, the
training steps left, the CPU-hours and the wall time. Starts no Ray and trains no trial.

Rates, in training steps per CPU-second of one trial (the process's clock, every thread:
what a trial's ``train_cpu_s`` bills, and unlike wall time blind to other processes on the
machine), come per algorithm and backend from the out dir's own history (the median of its
completed and stopped trials of that algorithm and backend: the steps of their last
checkpoint over their ``train_cpu_s``), else from short training runs measured here
(:func:`measure_rate`) on the smallest and the largest network of the grid's algorithm and
backend, the others priced between by their size (:class:`TrainingCost`). The evaluation of
a checkpoint under one test condition costs the median ``simulate_s + stl_s`` of the
history, else an evaluation of the grid's widest network (random weights: its inference is
what it adds) timed here under each test condition. What is measured here is kept for this
machine (:mod:`quadsweep.sweep.machine_rates`): a later dry run of the same work prices it
from the same figure, not from a new few seconds of a drifting machine, unless told to
``--remeasure``. The wall time assumes each trial keeps its CPUs busy and the trials pack
perfectly onto the concurrent slots: a lower bound.

With a scheduler, every trial trained to the end is an upper bound. Under ASHA the dry run
also gives an expected figure: the upper bound's learned-trial seconds times the share of
checkpoints that ASHA lets the trials reach, :func:`asha_expected_share`, assumed from a
model of its promotions, not measured: the trials arrive in a random order (the sweep
shuffles them) with scores whose ranks hold from rung to rung, and at each rung ``grace *
reduction^k`` below the last checkpoint a trial goes on when its score is at least the ``1 -
1/reduction`` quantile of those recorded at that rung so far, itself included (Ray Tune's
rule), which lets the first trials through. On ``bench/pruning.py``'s 16-trial grid (grace
1, reduction 4, 18 checkpoints) the model gives 0.306, where that benchmark's 200-order
replay of real learning curves measured a median of 0.305. The median stopping rule has no
such model: its figure stays the upper bound.
"""

from __future__ import annotations

import bisect
import contextlib
import itertools
import os
import statistics
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np

from quadsweep.pipeline.spec import TrialSpec
from quadsweep.sweep import machine_rates
from quadsweep.sweep.cpus import on_one_cpu
from quadsweep.sweep.grid import Grid


def asha_expected_share(
    n_trials: int,
    grace: int,
    reduction: int,
    checkpoints: int,
    samples: int | None = None,
    seed: int = 0,
    prior: int = 0,
) -> float:
    """The expected share of the learned trials' checkpoints that ASHA lets them reach (the
    module docstring's model), over ``samples`` seeded random arrival orders (default: enough
    for 64,000 trials in all, a standard error near 0.001). ``prior``: trials that arrived
    before these (a re-run replays its done trials to the scheduler first): they fill the
    rungs, and only the ``n_trials`` after them are counted."""
    if n_trials <= 0:
        return 1.0
    samples = samples or max(200, 64_000 // n_trials)
    rungs, r = [], grace
    while r < checkpoints:
        rungs.append(r)
        r *= reduction
    rng = np.random.default_rng(seed)
    q = 1.0 - 1.0 / reduction
    total = 0
    for _ in range(samples):
        recorded: dict[int, list[float]] = {r: [] for r in rungs}
        for i, score in enumerate(rng.random(prior + n_trials)):
            reached = checkpoints
            for r in rungs:
                bisect.insort(recorded[r], score)
                if score < _quantile(recorded[r], q):
                    reached = r
                    break
            if i >= prior:
                total += reached
    return total / (samples * n_trials * checkpoints)


def _quantile(ordered: list[float], q: float) -> float:
    """numpy's default (linear) percentile of a sorted list."""
    pos = q * (len(ordered) - 1)
    lo = int(pos)
    hi = min(lo + 1, len(ordered) - 1)
    return ordered[lo] + (ordered[hi] - ordered[lo]) * (pos - lo)


class Estimate(NamedTuple):
    counts: dict[str, int]  # new, completed, stopped, to_resume, failed
    steps_left: int
    rates: dict[tuple[str, str], tuple[float, str]]  # (algo, backend) -> (steps/s, its source)
    eval_s: tuple[float, str]  # one checkpoint under one test condition
    cpu_hours: float
    wall_hours: float
    concurrency: int
    cpus_per_trial: int
    expected_cpu_hours: float | None = None  # under ASHA: the model's expected bill
    asha_share: float | None = None
    # (algo, backend) -> how its other networks and its start-up are priced, where measured
    rate_notes: dict[tuple[str, str], str] | None = None


def _history(out: Path) -> tuple[dict[tuple[str, str], list[float]], list[float], dict[str, dict]]:
    """Finished trials' steps per CPU-second by (algo, backend), evaluation seconds, rows."""
    import json

    from quadsweep.store.results import read_metric_table, read_trial_rows

    rates: dict[tuple[str, str], list[float]] = {}
    evals: list[float] = []
    rows = read_trial_rows(out)
    for trial_id, row in rows.items():
        table = read_metric_table(out, trial_id, "evaluations", ["checkpoint_step", "simulate_s", "stl_s"])
        records = table.to_pylist() if table is not None else []
        evals += [r["simulate_s"] + r["stl_s"] for r in records]
        trained = max((r["checkpoint_step"] for r in records), default=0)
        if row["status"] in ("completed", "stopped") and trained and (row.get("train_cpu_s") or 0) > 0:
            backend = json.loads(row["spec_json"]).get("backend", "sb3")
            rates.setdefault((row["algo"], backend), []).append(trained / row["train_cpu_s"])
    return rates, evals, rows


WINDOWS = 3
MIN_WINDOW = 100  # steps: below this a window times the callbacks more than the training
SETTLED = 10_000  # steps after learning starts: an off-policy step's cost has settled by then


def measure_rate(
    spec: TrialSpec, steps: int | None = None, warmup: int | None = None, bind: bool = True
) -> float:
    """:func:`measure_training`'s rate alone."""
    return measure_training(spec, steps, warmup, bind)[0]


def measurement_windows(total_steps: int, start: int, rollout: int = 0) -> tuple[int, int]:
    """(warmup, steps) of a rate measurement's windows: an off-policy algorithm's 1,000 steps
    after ``SETTLED`` steps, or a tenth of a shorter trial, at least 300; PPO's one rollout
    after its first (whole rollouts: one update each). TD3's and SAC's steps cost 15-20% more
    from about 10,000 steps on than in the first thousands (docs/experiments/study-priced). A
    trial too short for them is timed on windows that fit in it: a grid of 1,000-step trials
    is not priced by training 3,300 steps per network."""
    if rollout:
        return rollout + 1, rollout
    warmup, steps = max(300, min(SETTLED, (total_steps - start) // 10)), 1000
    if total_steps - start - warmup < WINDOWS * steps:
        warmup = min(300, max(1, (total_steps - start) // 10))
        steps = max(MIN_WINDOW, (total_steps - start - warmup) // WINDOWS)
    return warmup, steps


def measure_training(
    spec: TrialSpec, steps: int | None = None, warmup: int | None = None, bind: bool = True
) -> tuple[float, float]:
    """Training steps per CPU-second of ``spec``'s algorithm, backend and hyperparameters on
    this machine, on one thread and (``bind``) one CPU (:func:`on_one_cpu`) as a trial of one
    CPU runs: the best of ``WINDOWS`` consecutive windows of ``steps`` steps, from ``warmup``
    steps after learning starts (the first updates compile SBX's JAX functions: not the rate
    of a long run). The best window, not the mean: what the machine's other work adds is
    noise on top of the cost, never below it. Defaults (:func:`measurement_windows`): an
    off-policy algorithm windows of 1,000 steps once its steps' cost has settled; PPO windows
    of one rollout of ``n_steps`` (so each holds exactly one update) after its first rollout and
    update (the first update compiles).

    Also the trial's start-up, in CPU-seconds: building the env and the model and training
    to the first window, less those steps at the windows' rate (the compile of the first
    updates, mostly; the steps before learning starts cost less than a window's, so this
    errs high). A trial pays it once, however early the scheduler stops it: in the study's
    sac-nominal bracket about 5 CPU-s of each trial's, most of a trial stopped at its first
    checkpoint."""
    os.environ.setdefault(  # as quadsweep.pipeline.trial binds a one-CPU trial, before JAX starts
        "XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
    )
    import torch
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import Logger

    from quadsweep.pipeline.model import build_model
    from quadsweep.pipeline.train import make_env

    torch.set_num_threads(1)
    t0 = time.process_time()
    model = build_model(spec, make_env(spec))
    model.set_logger(Logger(None, []))
    start = int(getattr(model, "learning_starts", 0))
    # on-policy (PPO): its rollout length; off-policy models' n_steps are n-step returns
    rollout = int(model.n_steps) * int(getattr(model, "n_envs", 1) or 1) if spec.algo == "ppo" else 0
    default_warmup, default_steps = measurement_windows(spec.total_steps, start, rollout)
    warmup = default_warmup if warmup is None else warmup
    steps = default_steps if steps is None else steps
    marks = {start + warmup + k * steps: 0.0 for k in range(WINDOWS + 1)}

    class Clock(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps in marks:
                marks[self.num_timesteps] = time.process_time()
            return self.num_timesteps < max(marks)

    with on_one_cpu() if bind else contextlib.nullcontext():
        model.learn(total_timesteps=max(marks) + max(rollout, 1), callback=Clock(), progress_bar=False)
    clock = [marks[k] for k in sorted(marks)]
    per_step = min(b - a for a, b in itertools.pairwise(clock)) / steps
    first = min(marks)
    return 1.0 / per_step, max(0.0, clock[0] - t0 - first * per_step)


def _evaluation_seconds(spec: TrialSpec) -> float:
    """One evaluation of ``spec`` under each of its test conditions, their mean in seconds
    (after a compile): its network with random weights for a learned trial (a network's
    inference is most of what it adds to the simulation: 0.35 s against PID2's 0.13 s per
    evaluation in the study's sac-nominal bracket), PID2 for a baseline."""
    from quadsweep.env.observations import observation_bounds
    from quadsweep.env.policy import PolicyController
    from quadsweep.pipeline.checkpoint import MlpActor
    from quadsweep.pipeline.evaluate import controller_for, evaluate_controller

    if spec.is_baseline:
        ctl = controller_for("pid2")
    else:
        rng = np.random.default_rng(0)
        sizes = [len(observation_bounds(spec.obs, spec.train_condition)[0]), *spec.layers, 3]
        pairs = zip(sizes, sizes[1:], strict=False)
        weights = tuple(rng.normal(0, 1 / np.sqrt(a), (a, b)).astype(np.float32) for a, b in pairs)
        biases = tuple(np.zeros(b, np.float32) for b in sizes[1:])
        ctl = PolicyController(MlpActor(weights, biases), spec.obs, spec.train_condition, model=spec.model)
    conditions = spec.eval.test_conditions
    evaluate_controller(ctl, spec.eval, conditions[0], spec.model)  # compile
    t0 = time.process_time()  # the CPU's seconds, as the bill: blind to the machine's other work
    for condition in conditions:
        evaluate_controller(ctl, spec.eval, condition, spec.model)
    return (time.process_time() - t0) / len(conditions)


def network_size(spec: TrialSpec) -> int:
    """The parameters of a trial's actor and two critics, from its layers and observation: the
    size its training cost per step grows with (between a fixed part and a matrix part)."""
    from quadsweep.env.observations import observation_bounds

    obs = len(observation_bounds(spec.obs, spec.train_condition)[0])

    def dense(sizes: tuple[int, ...]) -> int:
        return sum(a * b + b for a, b in itertools.pairwise(sizes))

    return dense((obs, *spec.layers, 3)) + 2 * dense((obs + 3, *spec.layers, 1))


class TrainingCost(NamedTuple):
    """A trial's training CPU-seconds: a start-up, then per step a cost linear in its
    :func:`network_size` between the two networks measured (the grid's smallest and largest
    of an algorithm). Measured on the study's sac-nominal bracket, a step cost 0.74 ms plus
    3e-5 ms per parameter, and a trial's start-up 5 CPU-s: pricing every trial at its
    largest network's rate overstated the bill about twice."""

    startup_s: float
    small: tuple[int, float]  # (size, CPU-seconds per step)
    large: tuple[int, float]

    def seconds(self, spec: TrialSpec, steps: int) -> float:
        if steps <= 0:
            return 0.0
        (p0, c0), (p1, c1) = self.small, self.large
        c = c1 if p1 == p0 else c0 + (c1 - c0) * (network_size(spec) - p0) / (p1 - p0)
        return self.startup_s + steps * max(c, min(c0, c1))


def _measured_training(spec: TrialSpec, remeasure: bool) -> tuple[float, float, str]:
    """(steps per CPU-second, start-up CPU-seconds, where from) of ``spec``, kept for the machine."""
    found: dict[str, float] = {}

    def run() -> float:
        found["rate"], found["startup"] = measure_training(spec)
        return found["rate"]

    rate, source = machine_rates.measured(
        machine_rates.training_key(spec), f"measured here on {spec.layers_text()}", run, remeasure
    )
    startup, _ = machine_rates.measured(
        machine_rates.startup_key(spec),
        "a trial's start-up",
        lambda: found["startup"] if "startup" in found else measure_training(spec)[1],
        remeasure,
    )
    return rate, startup, source


def training_costs(
    specs: list[TrialSpec],
    history_rates: dict[tuple[str, str], list[float]] | None = None,
    remeasure: bool = False,
) -> tuple[dict, dict[tuple[str, str], TrainingCost], dict[tuple[str, str], str]]:
    """Per (algo, backend) of the learned ``specs``: the rate and its source, the cost model
    (:class:`TrainingCost`, from the largest and smallest network measured here, or an out
    dir's ``history_rates``), and how the dry run describes it."""
    rates: dict[tuple[str, str], tuple[float, str]] = {}
    costs: dict[tuple[str, str], TrainingCost] = {}
    notes: dict[tuple[str, str], str] = {}
    history_rates = history_rates or {}
    for key in sorted({(spec.algo, spec.backend) for spec in specs}):
        if key in history_rates:
            rate = statistics.median(history_rates[key])
            rates[key] = (rate, "this out dir's history")
            costs[key] = TrainingCost(0.0, (0, 1.0 / rate), (0, 1.0 / rate))  # its start-ups are in it
            continue
        same = [s for s in specs if (s.algo, s.backend) == key]
        largest, smallest = max(same, key=network_size), min(same, key=network_size)
        large_rate, startup, source = _measured_training(largest, remeasure)
        small_rate, note = large_rate, ""
        if network_size(smallest) < network_size(largest):
            small_rate, _, _ = _measured_training(smallest, remeasure)
            note = f"; {small_rate:,.0f} on {smallest.layers_text()}, the others between by their size"
        rates[key] = (large_rate, source)
        notes[key] = f"{note}; {startup:.1f} CPU-s of start-up a trial"
        costs[key] = TrainingCost(
            startup, (network_size(smallest), 1.0 / small_rate), (network_size(largest), 1.0 / large_rate)
        )
    return rates, costs, notes


def estimate(grid: Grid, out: Path, workers: int | None = None, remeasure: bool = False) -> Estimate:
    """The cost of running ``grid`` into ``out`` from where it stands. Rates and evaluation
    seconds measured here are kept for this machine (quadsweep.sweep.machine_rates) and reused by later
    dry runs unless ``remeasure``."""
    from quadsweep.pipeline.trial_state import DONE
    from quadsweep.store.results import evaluated_steps

    history_rates, history_evals, rows = _history(Path(out))
    counts = {"new": 0, "completed": 0, "stopped": 0, "to_resume": 0, "failed": 0}
    left: list[tuple[TrialSpec, int, int]] = []  # (spec, steps left, evaluations left)
    for spec in grid.all_trials:
        row = rows.get(spec.trial_id)
        status = row["status"] if row else None
        if status in DONE:
            counts[status] += 1
            continue
        counts["new" if row is None else "failed" if status == "failed" else "to_resume"] += 1
        conditions = len(spec.eval.test_conditions)
        if spec.is_baseline:
            left.append((spec, 0, conditions))
            continue
        done = evaluated_steps(out, spec.trial_id) if row is not None and status != "failed" else set()
        last = max(done, default=0)
        left.append((spec, spec.total_steps - last, (spec.checkpoints - len(done)) * conditions))
    rates, costs, notes = training_costs(
        [s for s, _, _ in left if not s.is_baseline], history_rates, remeasure
    )
    if history_evals:
        eval_s = (statistics.median(history_evals), "this out dir's history")
    elif left:
        # the widest network (the dearest inference), else PID2
        learned = [s for s, _, _ in left if not s.is_baseline]
        first = max(learned, key=lambda s: (sum(s.layers), len(s.layers))) if learned else left[0][0]
        what = f"a {first.layers_text()} network's evaluation" if learned else "a PID2 evaluation"
        eval_s = machine_rates.measured(
            machine_rates.evaluation_key(first),
            f"{what} timed here",
            lambda: _evaluation_seconds(first),
            remeasure,
        )
    else:
        eval_s = (0.0, "nothing left")
    cpus = grid.resources.cpus_per_trial
    concurrency = workers or grid.resources.workers or max(1, (os.cpu_count() or 1) // cpus)
    # CPU-seconds per trial: its start-up and training at its networks' cost, and its evaluations
    startups = [
        0.0 if spec.is_baseline or steps <= 0 else costs[spec.algo, spec.backend].startup_s
        for spec, steps, _ in left
    ]
    trial_seconds = [
        (0.0 if spec.is_baseline else costs[spec.algo, spec.backend].seconds(spec, steps))
        + n_evals * eval_s[0]
        for spec, steps, n_evals in left
    ]
    total_s = sum(trial_seconds)
    expected, share = None, None
    if grid.tune.scheduler == "asha":
        # a trial pays its start-up however early it is stopped: only the rest is saved
        learned = [
            (spec, s - f)
            for (spec, _, _), s, f in zip(left, trial_seconds, startups, strict=True)
            if not spec.is_baseline
        ]
        if learned:
            checkpoints = int(statistics.median(spec.checkpoints for spec, _ in learned))
            tune = grid.tune
            by_bracket: dict[tuple, list[float]] = {}  # one scheduler per bracket (tune.brackets)
            for spec, seconds in learned:
                by_bracket.setdefault(tune.bracket_of(spec), []).append(seconds)
            saved, learned_s = 0.0, sum(s for _, s in learned)
            for key, seconds in by_bracket.items():
                # a re-run replays the bracket's done trials to its scheduler first
                prior = sum(
                    1
                    for t in grid.trials
                    if tune.bracket_of(t) == key and rows.get(t.trial_id, {}).get("status") in DONE
                )
                part = asha_expected_share(
                    len(seconds), tune.grace_period, tune.reduction_factor, checkpoints, prior=prior
                )
                saved += sum(seconds) * (1.0 - part)
            share = 1.0 - saved / learned_s if learned_s > 0 else 1.0
            expected = (total_s - saved) / 3600.0
    return Estimate(
        counts,
        sum(steps for _, steps, _ in left),
        rates,
        eval_s,
        cpu_hours=total_s / 3600.0,
        wall_hours=total_s / cpus / concurrency / 3600.0,
        concurrency=concurrency,
        cpus_per_trial=cpus,
        expected_cpu_hours=expected,
        asha_share=share,
        rate_notes=notes,
    )


def estimate_lines(grid: Grid, est: Estimate) -> list[str]:
    c = est.counts
    lines = [
        f"sweep {grid.name} (dry run: no Ray started, nothing trained)",
        f"trials: {sum(c.values())} (new {c['new']}, completed {c['completed']}, stopped {c['stopped']}, "
        f"to resume {c['to_resume']}, failed {c['failed']})",
        f"training steps left: {est.steps_left:,}",
    ]
    for (algo, backend), (rate, source) in sorted(est.rates.items()):
        note = (est.rate_notes or {}).get((algo, backend), "")
        lines.append(f"  {algo} ({backend}): {rate:.0f} steps per CPU-second ({source}){note}")
    lines.append(f"  evaluation: {est.eval_s[0]:.2f} s per checkpoint and test condition ({est.eval_s[1]})")
    bound = (
        " (an upper bound: the scheduler stops some trials early)" if grid.tune.scheduler != "none" else ""
    )
    lines.append(
        f"estimate: {est.cpu_hours:,.2f} CPU-hours{bound}; {est.wall_hours:,.2f} h of wall time on "
        f"{est.concurrency} concurrent trials of {est.cpus_per_trial} CPU(s) (perfect packing: a lower bound)"
    )
    if est.expected_cpu_hours is not None:
        lines.append(
            f"expected under ASHA: {est.expected_cpu_hours:,.2f} CPU-hours: the learned trials at "
            f"{est.asha_share:.3f} of their checkpoints (assumed, from a model of ASHA's promotions "
            f"in a random order, quadsweep.sweep.estimate; the rates above are measured)"
        )
    return lines
