"""Benchmark of early stopping: one grid of learned TD3 trials on multi-axis queries, the
paper's reward unless ``--overshoot-penalty W``, run in one benchmark run: every trial to the
end with SB3 and with SBX (at the same number of gradient updates, 8 every 8 steps), then
each early-stopping setting (``--stopping``: Ray Tune's ASHA or its median stopping rule;
the default, ASHA at grace 1 and reduction 4, was chosen on seed 0) with SB3 and with SBX.
For each: the training CPU-seconds (the trials' ``train_cpu_s``; ``train_wall_s`` beside it)
and the best ``stl_score``, selected on the stored evaluations (the validation queries) and
then measured on fresh test queries (eval seed 1000), with the CPU-hours of
``grids/paper.yaml`` (its dry-run estimate, made at the start of the run) projected from the
measured fractions.

Three grids (``--grid``):

- ``architectures`` (the default): TD3's depths 1-2 in ``grids/paper.yaml``, 30 trials:
  depths 1-2 x widths 4-64 x the three observation sets, one training seed (``--seed``):
  grid points that differ, as in the study;
- ``corner``: its 16-trial corner (widths 8-64, err3 and rates_err6), for longer runs
  (``--steps 90000 --checkpoints 18``: three ASHA rungs, as on the paper's 30 checkpoints,
  where the 45,000 steps in 9 checkpoints have two);
- ``seeds``: one recipe (32x32, err3) over 8 training seeds: only seed noise to rank on, the
  hard case for any early stopping.

Choose the setting on one ``--seed`` and quote it on another: never on the numbers
reported.

``--replay DIR`` trains nothing: it replays each setting on the stored curves of a kept
run's full grids (``DIR/full_sb3``, ``DIR/full_sbx``) with the sweep's own scheduler (Ray
Tune's) and start order, two workers, each checkpoint costing its trial's
``train_cpu_s`` / checkpoints, for ``--orders`` seeded start orders: how much of one run's
fraction is its start order's draw, and whether the full grid's best (on the validation
queries) survives. The order of ``tune.seed`` 0 is the one the measured run had.

Usage: ``python -m bench.pruning [--json] [--quick] [--grid G] [--seed N]
[--stopping GRACE:REDUCTION:RANK|median:GRACE:RANK,...] [--keep DIR | --replay DIR
[--orders N]]``; the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import heapq
import json
import statistics
import tempfile
from pathlib import Path
from typing import NamedTuple

import duckdb

from bench.common import report
from quadsweep.pipeline.evaluate import evaluate_controller
from quadsweep.pipeline.spec import TrialSpec
from quadsweep.pipeline.trial import checkpoint_controller
from quadsweep.store import schema as S
from quadsweep.store.database import open_readonly
from quadsweep.sweep.estimate import estimate
from quadsweep.sweep.grid import Grid, load_grid, parse_grid
from quadsweep.sweep.orchestrate import make_scheduler, run_sweep, scheduling_order, tune_metrics

TEST_SEED = 1000
PAPER_GRID = Path(__file__).resolve().parent.parent / "grids" / "paper.yaml"


RANKS_ON = {"latest": "stl_score/nominal", "best": "stl_score_best/nominal"}


class Stopping(NamedTuple):
    """One early-stopping setting: Ray Tune's ASHA (``GRACE:REDUCTION:RANK``) or its median
    stopping rule (``median:GRACE:RANK``), ranking on the latest or the best checkpoint."""

    scheduler: str  # asha | median
    grace_period: int  # in checkpoints
    reduction_factor: int  # ASHA's; 0 for the median rule
    ranks_on: str  # a key of RANKS_ON

    def run_name(self, backend: str) -> str:
        if self.scheduler == "median":
            return f"median_{backend}_g{self.grace_period}_{self.ranks_on}"
        return f"asha_{backend}_g{self.grace_period}_r{self.reduction_factor}_{self.ranks_on}"

    def tune_block(self) -> dict:
        block = {"scheduler": self.scheduler, "grace_period": self.grace_period}
        if self.scheduler == "asha":
            block["reduction_factor"] = self.reduction_factor
        return {**block, "metric": RANKS_ON[self.ranks_on]}


def parse_stopping(text: str) -> list[Stopping]:
    settings = []
    for item in text.split(","):
        parts = item.split(":")
        try:
            if parts[0] == "median":
                _, grace, ranks_on = parts
                setting = Stopping("median", int(grace), 0, ranks_on)
            else:
                grace, reduction, ranks_on = parts
                setting = Stopping("asha", int(grace), int(reduction), ranks_on)
        except ValueError:
            raise SystemExit(
                f"--stopping: {item!r} is not GRACE:REDUCTION:RANK or median:GRACE:RANK"
            ) from None
        if ranks_on not in RANKS_ON:
            raise SystemExit(f"--stopping: {ranks_on!r} in {item!r}; expected latest or best")
        settings.append(setting)
    return settings


def axes(kind: str, seed: int) -> dict:
    if kind == "seeds":
        return {"algo": ["td3"], "layers": [[32, 32]], "seed": list(range(8))}
    if kind == "corner":
        return {
            "algo": ["td3"],
            "depths": [1, 2],
            "widths": [8, 16, 32, 64],
            "obs": ["err3", "rates_err6"],
            "seed": [seed],
        }
    return {
        "algo": ["td3"],
        "depths": [1, 2],
        "widths": [4, 8, 16, 32, 64],
        "obs": ["err3", "rates_err6", "rates_err_thrust7"],
        "seed": [seed],
    }


def grid(
    name: str,
    grid_axes: dict,
    steps: int,
    checkpoints: int,
    backend: str,
    stopping: Stopping | None,
    penalty: float,
) -> dict:
    hyper = {"learning_starts": 1000, "batch_size": 256}
    if backend == "sbx":  # the same updates, in batches: what makes SBX fast
        hyper.update(train_freq=8, gradient_steps=8)
    out = {
        "name": name,
        "axes": grid_axes,
        "total_steps": steps,
        "checkpoints": checkpoints,
        "query_mode": "multi_axis",
        "overshoot_penalty": penalty,
        "hyperparams": {"td3": hyper},
        "action_noise": {"td3": {"kind": "normal", "sigma": 0.1}},
        "eval": {"queries": 100},
        "backend": backend,
        "resources": {"workers": 2},
    }
    if stopping is not None:
        out["tune"] = stopping.tune_block()
    return out


def best_on_test_queries(out: Path) -> tuple[float, float, str]:
    """(validation stl_score, test stl_score, checkpoint) of the best stored checkpoint."""
    con = open_readonly(out)
    try:
        row = con.execute(
            "SELECT e.trial_id, e.checkpoint_step, e.stl_score, t.spec_json FROM evaluations e "
            "JOIN trials t USING (trial_id) WHERE e.test_condition = 'nominal' "
            # DuckDB orders NaN above every number: a checkpoint without a score ranks last.
            "ORDER BY CASE WHEN isnan(e.stl_score) THEN NULL ELSE e.stl_score END DESC NULLS LAST, "
            "e.trial_id LIMIT 1"
        ).fetchall()[0]
    finally:
        con.close()
    trial_id, step, validation, spec_json = row
    spec = TrialSpec.from_stored({**json.loads(spec_json), "identity": trial_id})
    ctl = checkpoint_controller(out, spec, step)
    test_eval = dataclasses.replace(spec.eval, eval_seed=TEST_SEED)
    test = evaluate_controller(ctl, test_eval, "nominal", spec.model).metrics[S.STL_SCORE]
    layers = "x".join(map(str, spec.layers))
    return validation, test, f"{spec.obs} {layers} seed {spec.seed} @ {step}"


def train_seconds(out: Path) -> tuple[float, float]:
    """(CPU, wall) training seconds of every trial."""
    con = open_readonly(out)
    try:
        cpu, wall = con.execute("SELECT sum(train_cpu_s), sum(train_wall_s) FROM trials").fetchall()[0]
    finally:
        con.close()
    return float(cpu or 0.0), float(wall or 0.0)


class StoredCurves(NamedTuple):
    scores: dict[str, dict[int, float]]  # trial_id -> checkpoint step -> validation stl_score
    evaluation_s: dict[str, dict[int, float]]  # trial_id -> checkpoint step -> its evaluation's s
    checkpoint_cpu_s: dict[str, float]  # trial_id -> CPU-seconds of one checkpoint's training
    train_cpu_s: float  # of the whole run


def stored_curves(out: Path) -> StoredCurves | None:
    """A finished full run's curves, from its Parquet files (safe to read while another run's
    driver writes its database); None until every learned trial completed (or was stopped)."""
    con = duckdb.connect()
    try:
        trials = con.execute(
            "SELECT trial_id, status, train_cpu_s, checkpoints FROM read_parquet(?) WHERE total_steps > 0",
            [str(out / "results" / "*" / "trial.parquet")],
        ).fetchall()
        if not trials or any(status not in ("completed", "stopped") for _, status, _, _ in trials):
            return None
        rows = con.execute(
            "SELECT DISTINCT trial_id, checkpoint_step, stl_score, simulate_s + stl_s FROM read_parquet(?) "
            "WHERE test_condition = 'nominal'",
            [str(out / "results" / "*" / "evaluations*.parquet")],  # the trials end compacted
        ).fetchall()
    finally:
        con.close()
    scores: dict[str, dict[int, float]] = {}
    evaluation: dict[str, dict[int, float]] = {}
    for trial_id, step, score, seconds in rows:
        # NaN (no plateau) as the sweep reports it to Tune: the worst score
        scores.setdefault(trial_id, {})[int(step)] = float(score) if score == score else float("-inf")
        evaluation.setdefault(trial_id, {})[int(step)] = float(seconds)
    per_checkpoint = {t: cpu / n for t, _, cpu, n in trials}
    return StoredCurves(scores, evaluation, per_checkpoint, sum(cpu for _, _, cpu, _ in trials))


class ReplayedTrial(NamedTuple):
    """What a scheduler keeps of a trial: its id (the median rule keys on the trial itself,
    which must hash; a TrialSpec holds dicts)."""

    trial_id: str


class _NoneWaiting:
    """The controller the median rule asks for waiting trials: under the sweep's concurrency
    limit Tune creates a trial only when a worker is free, so none ever waits."""

    @staticmethod
    def get_live_trials() -> list:
        return []


def replay_once(curves: StoredCurves, full: Grid, scheduled: Grid, workers: int) -> tuple[float, set]:
    """(CPU-seconds, the (trial_id, step) evaluated) of the scheduled run ``scheduled`` on the
    stored curves of the full run ``full``: the sweep's own scheduler and start order. A
    checkpoint takes its training, then its evaluation (which costs no training CPU)."""
    first = scheduled.trials[0]
    scheduler = make_scheduler(scheduled.tune, first.checkpoints)
    scheduler.set_search_properties(scheduled.tune.metric, scheduled.tune.mode)
    # The grids differ only in their tune block: the same position is the same grid point.
    same_point = {s.trial_id: f.trial_id for s, f in zip(scheduled.trials, full.trials, strict=True)}
    queue = scheduling_order(scheduled.tune, list(scheduled.trials))
    running: list[tuple[float, int, TrialSpec, int, dict]] = []  # (done at, tie, spec, step, best)
    spent, seen, tie = 0.0, set(), 0

    def checkpoint(spec: TrialSpec, step: int, at: float, best: dict) -> None:
        nonlocal tie
        full_id = same_point[spec.trial_id]
        took = curves.checkpoint_cpu_s[full_id] + curves.evaluation_s[full_id][step]
        tie += 1
        heapq.heappush(running, (at + took, tie, spec, step, best))

    def start(at: float) -> None:
        if queue:
            spec = queue.pop(0)
            scheduler.on_trial_add(None, ReplayedTrial(spec.trial_id))
            checkpoint(spec, spec.checkpoint_every, at, {})

    for _ in range(workers):
        start(0.0)
    while running:
        clock, _, spec, step, best = heapq.heappop(running)
        full_id = same_point[spec.trial_id]
        spent += curves.checkpoint_cpu_s[full_id]
        seen.add((full_id, step))
        score = {"nominal": {"stl_score": curves.scores[full_id][step]}}
        metrics = tune_metrics(spec, step, score, 0.0, best)
        action = scheduler.on_trial_result(_NoneWaiting, ReplayedTrial(spec.trial_id), metrics)
        if action == "CONTINUE" and step < spec.total_steps:
            checkpoint(spec, step + spec.checkpoint_every, clock, best)
        else:
            start(clock)
    return spent, seen


def replay(
    where: Path, grid_axes: dict, steps: int, checkpoints: int, settings, penalty: float, orders: int
) -> dict:
    result: dict = {"replay_orders": orders}
    for backend in ("sb3", "sbx"):
        out = where / f"full_{backend}"
        if not out.exists():
            continue
        curves = stored_curves(out)
        if curves is None:
            result[f"full_{backend}_replay"] = "not finished"
            continue
        full = parse_grid(grid(f"full_{backend}", grid_axes, steps, checkpoints, backend, None, penalty))
        if any(t.trial_id not in curves.scores for t in full.trials):
            # trained by an older recipe (its ids differ): not this grid's curves
            result[f"full_{backend}_replay"] = "another trial identity"
            continue
        best_id, best_step = max(
            ((t, st) for t, by in curves.scores.items() for st in by), key=lambda k: curves.scores[k[0]][k[1]]
        )
        best = curves.scores[best_id][best_step]
        for setting in settings:
            name = setting.run_name(backend)
            data = grid(name, grid_axes, steps, checkpoints, backend, setting, penalty)
            fractions, kept, gaps = [], 0, []
            for seed in range(orders):
                data["tune"]["seed"] = seed
                spent, seen = replay_once(curves, full, parse_grid(data), workers=2)
                fractions.append(spent / curves.train_cpu_s)
                kept += (best_id, best_step) in seen
                gaps.append(best - max(curves.scores[t][st] for t, st in seen))
                if seed == 0:  # the order the measured run had
                    result[f"{name}_replay_seed0_fraction_of_full_{backend}"] = round(fractions[-1], 3)
            deciles = statistics.quantiles(fractions, n=10)
            result[f"{name}_replay_fraction_of_full_{backend}_median"] = round(
                statistics.median(fractions), 3
            )
            result[f"{name}_replay_fraction_of_full_{backend}_p10_p90"] = [
                round(deciles[0], 3),
                round(deciles[-1], 3),
            ]
            result[f"{name}_replay_keeps_best_share"] = round(kept / orders, 3)
            result[f"{name}_replay_validation_gap_median"] = round(statistics.median(gaps), 2)
            measured = stored_curves(where / name) if (where / name).exists() else None
            if measured is not None:
                fraction = measured.train_cpu_s / curves.train_cpu_s
                result[f"{name}_measured_fraction_of_full_{backend}"] = round(fraction, 3)
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    parser.add_argument("--quick", action="store_true", help="a third of the steps and checkpoints")
    parser.add_argument("--grid", choices=("architectures", "corner", "seeds"), default="architectures")
    parser.add_argument(
        "--seed", type=int, default=1, help="the training seed of the architectures and corner grids"
    )
    parser.add_argument("--steps", type=int, default=45_000, help="per trial")
    parser.add_argument("--checkpoints", type=int, default=9, help="per trial")
    parser.add_argument(
        "--stopping",
        "--asha",
        type=parse_stopping,
        default="1:4:latest",
        help="settings GRACE:REDUCTION:RANK (ASHA) or median:GRACE:RANK, RANK latest|best, comma-separated",
    )
    parser.add_argument(
        "--overshoot-penalty",
        type=float,
        default=0.0,
        help="the reward's overshoot shaping (0: the paper's reward; grids/paper-level.yaml uses 2)",
    )
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--keep", type=Path, help="write the runs' out dirs under DIR and keep them")
    where.add_argument("--replay", type=Path, help="replay the settings on the full runs kept under DIR")
    parser.add_argument("--orders", type=int, default=200, help="start orders to replay")
    args = parser.parse_args()
    steps, checkpoints = args.steps, args.checkpoints
    if args.quick:
        steps, checkpoints = steps // 3, max(1, checkpoints // 3)
    grid_axes = axes(args.grid, args.seed)
    if args.replay:
        got = replay(
            args.replay, grid_axes, steps, checkpoints, args.stopping, args.overshoot_penalty, args.orders
        )
        report({"grid": args.grid, "seed": args.seed, **got}, args.json)
        return
    result: dict = {
        "grid": args.grid,
        "seed": args.seed if args.grid != "seeds" else None,
        "steps_per_trial": steps,
        "checkpoints": checkpoints,
        "overshoot_penalty": args.overshoot_penalty,
    }
    # What `sweep run grids/paper.yaml --dry-run` says the full study costs here, now.
    paper_cpu_hours = estimate(load_grid(PAPER_GRID), Path(tempfile.gettempdir()) / "no-such-out").cpu_hours
    # Every trial to the end with SBX too: what the backend alone learns, apart from early stopping.
    runs: dict[str, tuple[str, Stopping | None]] = {"full_sb3": ("sb3", None), "full_sbx": ("sbx", None)}
    for setting in args.stopping:
        runs[setting.run_name("sb3")] = ("sb3", setting)
        runs[setting.run_name("sbx")] = ("sbx", setting)
    # --keep: the runs' out dirs stay, for `sweep report` and the dashboard afterwards.
    where = (
        contextlib.nullcontext(str(args.keep.resolve()))
        if args.keep
        else tempfile.TemporaryDirectory(prefix="qs-prune-", dir="/tmp")
    )
    with where as tmp:
        for name, (backend, setting) in runs.items():
            out = Path(tmp) / name
            data = grid(name, grid_axes, steps, checkpoints, backend, setting, args.overshoot_penalty)
            spec = parse_grid(data)
            result["trials"] = len(spec.trials)
            summary = run_sweep(spec, out, echo=lambda _: None)
            validation, test, where = best_on_test_queries(out)
            cpu, wall = train_seconds(out)
            result[f"{name}_train_cpu_s"] = round(cpu, 1)
            result[f"{name}_train_wall_s"] = round(wall, 1)
            result[f"{name}_stopped"] = summary.stopped
            result[f"{name}_best_validation"] = round(validation, 2)
            result[f"{name}_best_test"] = round(test, 2)
            result[f"{name}_best"] = where
    full = result["full_sb3_train_cpu_s"]
    for name in list(runs)[1:]:
        fraction = result[f"{name}_train_cpu_s"] / full
        result[f"{name}_cpu_fraction"] = round(fraction, 3)
        result[f"{name}_test_gap_points"] = round(
            result["full_sb3_best_test"] - result[f"{name}_best_test"], 2
        )
        result[f"paper_cpu_hours_{name}"] = round(paper_cpu_hours * fraction, 1)
    result["paper_cpu_hours_full_sb3"] = round(paper_cpu_hours, 1)
    report(result, args.json)


if __name__ == "__main__":
    main()
