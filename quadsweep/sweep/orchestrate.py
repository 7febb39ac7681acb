"""Run a grid on Ray Tune: an embedded local Ray by default, or an existing cluster.

Each Tune trial runs one pipelines trial (which resumes from its own checkpoints), reports
every evaluated checkpoint's metrics with ``tune.report``, and is retried by
``FailureConfig``. The driver owns the out dir for the run, is the database's only writer
(it ingests after every evaluated checkpoint and at the end), and watches the runtime
(:mod:`quadsweep.sweep.runtime`: its lifecycle and watchdog). Trials already completed in
the out dir (by trial_id) are skipped.
"""

from __future__ import annotations

import hashlib
import os
import time
from collections.abc import Callable
from contextlib import nullcontext
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

from quadsweep.pipeline.spec import TrialSpec
from quadsweep.pipeline.trial import run_trial
from quadsweep.pipeline.trial_state import (
    DONE,
    damaged_files,
    previous_started,
    previous_status,
    stored_reports,
)
from quadsweep.store.atomic import DiskFull
from quadsweep.store.database import DatabaseBusy, db_path, ingest
from quadsweep.store.outdir import OutDir
from quadsweep.sweep.cpus import claimed_cpus
from quadsweep.sweep.grid import Grid, TuneSpec, spec_of_config
from quadsweep.sweep.ownership import own_out_dir
from quadsweep.sweep.runtime import ray_runtime
from quadsweep.sweep.status import write_plan

if TYPE_CHECKING:
    from quadsweep.sweep.live import LiveView

class SweepSummary(NamedTuple):
    total: int
    completed: int
    stopped: int  # early, by the scheduler
    failed: int
    skipped: int
    database: Path

    @property
    def ok(self) -> bool:
        return self.completed + self.stopped == self.total


CLOCK = "checkpoint_index"  # the schedulers' time: a checkpoint's number within its trial


def tune_metrics(spec: TrialSpec, step: int, by_condition: dict, rate: float, best: dict) -> dict:
    """What a checkpoint reports to Tune: the first condition's numbers, ``stl_score/<label>``
    per test condition, and ``stl_score_best/<label>``, the trial's best so far (``best`` is
    updated): the report selects a trial's best checkpoint, so a scheduler may rank on it.

    A NaN score (no row saw a plateau: the worst controller) is reported as -inf. Tune's
    schedulers compare with ``<``, so a NaN would pass every cutoff, and Optuna fails a
    trial whose value is NaN; the database keeps the NaN."""
    first = next(iter(by_condition.values()))
    metrics = {k: v for k, v in first.items() if isinstance(v, int | float)}
    for condition, m in by_condition.items():
        score = m["stl_score"] if m["stl_score"] == m["stl_score"] else float("-inf")
        metrics[f"stl_score/{condition}"] = score
        best[condition] = max(best.get(condition, float("-inf")), score)
        metrics[f"stl_score_best/{condition}"] = best[condition]
    metrics.update(checkpoint_step=step, quadsweep_trial=spec.trial_id, steps_per_s=rate)
    metrics[CLOCK] = 0 if spec.is_baseline else step // spec.checkpoint_every
    return metrics


def _trainable(config: dict) -> None:
    """One Tune trial: a pipelines trial, reporting each evaluated checkpoint. A trial done
    already (a re-run, a search replaying its study) reports its stored checkpoints instead."""
    from ray import tune

    spec = spec_of_config(config)
    out = Path(config["out"])
    best: dict[str, float] = {}
    stored = stored_reports(out, spec)
    if previous_status(out, spec.trial_id)[0] in DONE and not damaged_files(out, spec.trial_id):
        for step, by_condition in stored:
            tune.report(tune_metrics(spec, step, by_condition, 0.0, best))
        return
    for _, by_condition in stored:  # a resumed trial's best so far includes its earlier checkpoints
        tune_metrics(spec, 0, by_condition, 0.0, best)
    t0 = time.perf_counter()

    def report(step: int, by_condition: dict) -> None:
        metrics = tune_metrics(spec, step, by_condition, step / max(time.perf_counter() - t0, 1e-9), best)
        if not spec.is_baseline and step >= spec.total_steps:
            last.append(metrics)  # reported once the trial's row is written (see below)
            return
        # Metrics only: the trial resumes from its own checkpoints, so a copy kept by Tune
        # would be read by nothing.
        tune.report(metrics)

    # A scheduler stops a trial at the report of its last step (max_t): that report comes
    # after run_trial has recorded the trial as completed, never before.
    last: list[dict] = []
    # On the embedded runtime, the trial's threads on CPUs no other trial holds (before JAX
    # starts: it sizes its pools from them); on a cluster, where the OS put them.
    binding = claimed_cpus(config["cpus"]) if config.get("bind") else nullcontext()
    try:
        with binding:
            run_trial(spec, out, threads=config["cpus"], report=report, raise_errors=True)
    except DiskFull as exc:  # the driver halts the sweep: a retry would meet the same disk
        from quadsweep.sweep.callbacks import DISK_FULL

        tune.report({DISK_FULL: exc.message(), "quadsweep_trial": spec.trial_id})
        return
    if last:
        tune.report(last[-1])


def trial_state(out: Path, spec: TrialSpec) -> str:
    return previous_status(out, spec.trial_id)[0]


def run_sweep(
    grid: Grid,
    out: str | Path,
    workers: int | None = None,
    address: str | None = None,
    max_failures: int = 2,
    echo: Callable[[str], None] = print,
    live: LiveView | None = None,
) -> SweepSummary:
    """Run every trial of the grid not yet completed in ``out``; ingest; summarise. The out dir
    is owned for the whole run: a second sweep on it is refused (:mod:`quadsweep.sweep.ownership`)."""
    out = Path(out).resolve()
    with own_out_dir(out):
        return _run_owned(grid, out, workers, address, max_failures, echo, live)


def _run_owned(
    grid: Grid,
    out: Path,
    workers: int | None,
    address: str | None,
    max_failures: int,
    echo: Callable[[str], None],
    live: LiveView | None,
) -> SweepSummary:
    from ray import tune

    asked = workers or grid.resources.workers  # None: as many as the runtime's CPUs allow
    cpus = grid.resources.cpus_per_trial
    specs = grid.all_trials
    # A trial with a damaged file runs again, done or not: the run re-creates the file.
    pending = [s for s in specs if trial_state(out, s) not in DONE or damaged_files(out, s.trial_id)]
    skipped = len(specs) - len(pending)
    echo(f"sweep {grid.name}: {len(specs)} trials ({skipped} already completed) -> {out}")
    replays = scheduler_replays(grid, out, pending)
    if replays:
        echo(
            f"replaying {len(replays)} done trials to the {grid.tune.scheduler} scheduler first "
            "(its rungs as in one run)"
        )
    # The trials known before Tune runs: with a search, a learned point is a template whose
    # trials the search proposes (they are counted as they start).
    known = [s for s in specs if s.is_baseline or grid.tune.search == "none"]
    plan = [
        {
            "trial_id": s.trial_id,
            "algo": s.algo,
            "layers": s.layers_text(),
            "total_steps": 0 if s.is_baseline else s.total_steps,
        }
        for s in known
    ]
    write_plan(out, grid.name, plan, asked)
    mean_steps = sum(0 if s.is_baseline else s.total_steps for s in pending) / max(len(pending), 1)
    total = len(specs)
    if grid.tune.search != "none":  # each point is a seeded study of num_samples trials
        total = len(grid.baselines) + len(grid.trials) * grid.tune.num_samples
    searched: dict[str, None] = {}
    if pending:
        # Embedded: this machine's CPUs (or workers x cpus_per_trial); a cluster: all of its CPUs.
        local_cpus = asked * cpus if asked else (os.cpu_count() or 1)
        with ray_runtime(out, local_cpus, address, echo) as runtime_cpus:
            concurrency = asked or max(1, runtime_cpus // cpus)
            echo(
                f"{concurrency} concurrent trials of {cpus} CPU(s) on a runtime of {runtime_cpus} CPUs"
                + (f" ({address})" if address else "")
            )
            write_plan(out, grid.name, plan, concurrency)
            from quadsweep.sweep.callbacks import (
                DriverLog,
                Halt,
                LiveIngest,
                ProgressDisplay,
                ProgressTracker,
                RecordStopped,
                WatchDisk,
            )

            replayed = frozenset(s.trial_id for s in replays)
            halt = Halt()
            log = DriverLog(OutDir(out).driver_log, halt)
            log.write("start", trials=len(pending), workers=concurrency)
            tracker = ProgressTracker(total, skipped, mean_steps, replayed)
            # In this order: a stopped trial's state is written before it is ingested, and
            # the display draws what the tracker has just counted.
            callbacks = [
                WatchDisk(halt, replayed),
                RecordStopped(out, replayed),
                LiveIngest(out, log, halt, replayed),
                tracker,
                ProgressDisplay(tracker, echo, live, replayed),
            ]
            stamp = time.strftime("%Y%m%d-%H%M%S")
            for i, (trials, space, samples) in enumerate(_tune_runs(grid, pending, replays)):
                tuner = tune.Tuner(
                    tune.with_resources(_trainable, {"cpu": cpus}),
                    param_space={
                        "trial": trials,
                        "search": space,
                        "out": str(out),
                        "cpus": cpus,
                        "bind": address is None,
                    },
                    tune_config=_tune_config(
                        grid.tune, grid, concurrency, searched=bool(space), samples=samples
                    ),
                    run_config=tune.RunConfig(
                        name=f"{grid.name}-{stamp}-{i}",
                        storage_path=str(OutDir(out).ray_results),
                        failure_config=tune.FailureConfig(max_failures=max_failures),
                        verbose=0,
                        callbacks=callbacks,
                    ),
                )
                tuner.fit()
                # Interrupted (Ctrl-C, a dead runtime, a full disk): trials it left running
                # are resumed by the next run, and the brackets after this one wait for it.
                if halt.reason is not None or tracker.running:
                    break
            searched = tracker.searched
            log.write("end", trials=len(pending))
        if halt.reason is not None:
            raise halt.reason
    try:
        for damage in ingest(out, wait_s=120.0).damaged:
            echo(f"{damage.line()}; left out of the database (run the same command again to re-create it)")
    except DatabaseBusy as exc:
        echo(f"warning: {exc}; the results are safe in {OutDir(out).results}: run `sweep ingest {out}`")
    states = [trial_state(out, s) for s in known] + [previous_status(out, i)[0] for i in searched]
    return SweepSummary(
        total,
        states.count("completed"),
        states.count("stopped"),
        states.count("failed"),
        skipped,
        db_path(out),
    )


def scheduler_replays(grid: Grid, out: Path, pending: list[TrialSpec]) -> list[TrialSpec]:
    """The done learned trials a re-run replays to its scheduler before the pending ones, in
    the order they first started: their stored checkpoints fill the rungs as they did the
    first time, so the trials left meet the same competition as in one uninterrupted run
    (without them, the first trials left at each rung would pass almost unopposed). Only
    those of brackets with trials left; none without a scheduler or with a search (its own
    replay)."""
    if grid.tune.scheduler == "none" or grid.tune.search != "none":
        return []
    left = {grid.tune.bracket_of(s) for s in pending if not s.is_baseline}  # brackets to run
    done = [s for s in grid.trials if grid.tune.bracket_of(s) in left and trial_state(out, s) in DONE]
    return sorted(done, key=lambda s: (str(previous_started(out, s.trial_id)), s.trial_id))


def search_domain(distribution: tuple[str, list]):
    """The Ray Tune domain of a grid distribution."""
    from ray import tune

    kind, args = distribution
    if kind == "choice":
        return tune.choice(args)
    return {"loguniform": tune.loguniform, "uniform": tune.uniform, "randint": tune.randint}[kind](*args)


def _tune_runs(
    grid: Grid, pending: list[TrialSpec], replays: list[TrialSpec] = ()
) -> list[tuple[object, dict, int]]:
    """The Tune runs of a sweep, as (trial or grid_search of trials, search space, samples).

    Without a search: one run over the pending points, after the scheduler's replays
    (:func:`scheduler_replays`; the driver's trial_id travels with each spec: workers never
    recompute it). With one: the pending baselines, then one seeded search per grid point
    (Ray Tune's searchers do not mix with grid_search); every point runs, and its done trials
    replay their results, so the same seed proposes the same values."""
    from ray import tune


    def grid_search(specs):
        return tune.grid_search([{**s.to_dict(), "identity": s.trial_id} for s in specs])

    if grid.tune.search == "none":
        ordered = scheduling_order(grid.tune, pending)
        baselines = [s for s in ordered if s.is_baseline]
        learned = [s for s in ordered if not s.is_baseline]
        # One Tune run (one scheduler) per bracket, its replays first (only brackets with
        # trials left have any: scheduler_replays); one bracket by default. The pending
        # baselines go with the first.
        brackets: dict[tuple, list[TrialSpec]] = {}
        for spec in [*replays, *learned]:
            brackets.setdefault(grid.tune.bracket_of(spec), []).append(spec)
        runs = list(brackets.values()) or [[]]
        runs[0] = [*baselines, *runs[0]]
        return [(grid_search(trials), {}, 1) for trials in runs if trials]
    runs = []
    baselines = [s for s in pending if s.is_baseline]
    if baselines:
        runs.append((grid_search(baselines), {}, 1))
    for point in grid.trials:
        space = {k: search_domain(d) for k, d in grid.search_space.get(point.algo, {}).items()}
        runs.append((point.to_dict(), space, grid.tune.num_samples))
    return runs


def scheduling_order(spec: TuneSpec, pending: list[TrialSpec]) -> list[TrialSpec]:
    """The order trials start in: the grid's, or under a scheduler the baselines and then the
    learned trials shuffled with ``tune.seed``.

    Asynchronous successive halving promotes a trial when it beats the trials that reached
    the rung before it, so the first ones at a rung go on almost unopposed; its analysis
    assumes they arrive in random order. A grid's order is not random (narrow networks
    before wide ones): when the later points are the better ones, nearly every trial beats
    the ones before it and trains to the end. A seeded shuffle restores the assumption; the
    same pending trials start in the same order on every run and machine."""
    if spec.scheduler == "none":
        return pending
    learned = sorted((s for s in pending if not s.is_baseline), key=lambda s: start_rank(spec.seed, s))
    return [s for s in pending if s.is_baseline] + learned


def start_rank(seed: int, spec: TrialSpec) -> str:
    """A trial's place in the seeded shuffle: a hash of the seed and its id alone, so that any
    part of a grid (a bracket run through ``--only``, the trials left after a stop) starts in
    the order the whole grid gives those trials."""
    return hashlib.sha256(f"{seed}:{spec.trial_id}".encode()).hexdigest()


def make_scheduler(spec: TuneSpec, checkpoints: int):
    """Ray Tune's own ASHA or median stopping rule on the clock ``checkpoint_index`` (the
    checkpoint's number, 1 to ``checkpoints``: trials of different step budgets, one per
    algorithm, share the rungs), with the grace period in checkpoints (Tune hands it the
    metric and mode)."""
    from ray.tune.schedulers import ASHAScheduler, MedianStoppingRule

    if spec.scheduler == "asha":
        return ASHAScheduler(
            time_attr=CLOCK,
            max_t=checkpoints,
            grace_period=spec.grace_period,
            reduction_factor=spec.reduction_factor,
        )
    return MedianStoppingRule(time_attr=CLOCK, grace_period=spec.grace_period)


def _tune_config(spec: TuneSpec, grid: Grid, concurrency: int, searched: bool = False, samples: int = 1):
    """Tune's config: the grid's concurrency, its scheduler (Ray Tune's own ASHA or median
    stopping rule, on the clock ``checkpoint_index``, with the grace period in checkpoints), and
    for a searched point Ray Tune's Optuna search, seeded, for ``samples`` trials."""
    from ray import tune

    if searched:
        from ray.tune.search.optuna import OptunaSearch

        # Tune hands the metric and mode to the search and the scheduler alike.
        search = {"search_alg": OptunaSearch(seed=spec.seed), "num_samples": samples}
        if spec.scheduler == "none":
            return tune.TuneConfig(
                metric=spec.metric,
                mode=spec.mode,
                max_concurrent_trials=concurrency,
                reuse_actors=False,
                **search,
            )
    else:
        search = {}
    if spec.scheduler == "none":
        return tune.TuneConfig(max_concurrent_trials=concurrency, reuse_actors=True)
    learned = grid.trials[0] if grid.trials else None
    # A stopped trial's actor must go with it (a reused one would keep training it).
    return tune.TuneConfig(
        metric=spec.metric,
        mode=spec.mode,
        scheduler=make_scheduler(spec, learned.checkpoints if learned else 1),
        max_concurrent_trials=concurrency,
        reuse_actors=False,
        **search,
    )
