"""The paper's whole study, sampled and measured: a stratified sample of
``grids/paper-fast.yaml`` run to the end under its own ASHA, what it cost, and what the
whole grid would cost.

- **Sample.** Every (algorithm, training condition) stratum of the grid keeps
  ``ceil(n / --fraction)`` of its configurations (default 1/8), drawn with ``--seed``: every
  algorithm and training condition is represented, in proportion. The sampled trials keep
  the ids they have in the whole grid (the same spec and study), so a later full run reuses
  them.
- **Cost.** Training CPU-seconds (the trials' ``train_cpu_s``), evaluation seconds (each
  evaluation's simulation and STL time, on one core), the driver's own CPU-seconds
  (``RUSAGE_SELF``; Ray's processes are its children and are not counted there), and the
  wall time.
- **Projection.** Per stratum, the mean cost of a sampled configuration times the stratum's
  size, summed: the whole grid's CPU-hours, with a 95% interval from a stratified bootstrap
  over the sampled configurations (seeded). That is the raw figure, and an upper one: Tune's
  ASHA is asynchronous and lets the first trials at a rung through, a larger share of a
  small population (``quadsweep.sweep.estimate.asha_expected_share``: 0.233 of the checkpoints for 44
  trials, 0.174 for 320, grace 1, reduction 4, 16 checkpoints; with ``tune.brackets``, per
  bracket). The sample's measured share is printed beside the model's for its size (the
  check of the model), and the corrected projection scales each stratum's cost by the
  model's share for its bracket in the whole grid over its share in the sample (assumed, as
  the dry run's is).
- **Quality.** Each algorithm's best checkpoint by the report's rule (validation queries,
  nominal), measured on fresh test queries (``--test-seed``), beside the paper's best rows.
- **The dry run.** ``sweep run grids/paper-fast.yaml --dry-run``'s expected bill, priced
  before the run, beside the projection.

Usage: ``python -m bench.study [--json] [--fraction 8] [--seed 0] [--out DIR] [--workers W]
[--test-seed 1000]``; the last line is one JSON object. About 1/7 of the grid's expected
bill: hours on a 2-core machine (``--out`` keeps and resumes the sweep).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import random
import resource
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.quality import OK, ROOT, on_test_queries
from quadsweep.dashboards.tables import build_report, select_best
from quadsweep.env.conditions import Condition
from quadsweep.store.database import open_readonly
from quadsweep.store.results import evaluated_steps
from quadsweep.sweep.estimate import asha_expected_share, estimate
from quadsweep.sweep.grid import Grid, load_grid
from quadsweep.sweep.orchestrate import run_sweep

GRID = ROOT / "grids" / "paper-fast.yaml"
# The paper's best rows (selected on its test queries; published-tables.md), OK rise / offset / overshoot.
PAPER_BEST = {"sac": (97.35, 99.54, 96.55), "ddpg": (99.05, 98.59, 98.21)}


def stratum(spec) -> tuple[str, str]:
    return spec.algo, spec.train_condition


def sample(grid: Grid, fraction: int, seed: int) -> tuple[Grid, dict[tuple[str, str], int]]:
    """The sampled grid (the baselines and ceil(n / fraction) trials of each stratum), and
    each stratum's size in the whole grid."""
    strata: dict[tuple[str, str], list] = {}
    for spec in grid.trials:
        strata.setdefault(stratum(spec), []).append(spec)
    rng = random.Random(seed)
    kept = []
    for key in sorted(strata):
        members = strata[key]
        kept += rng.sample(members, math.ceil(len(members) / fraction))
    return dataclasses.replace(grid, trials=tuple(kept)), {k: len(v) for k, v in strata.items()}


def projection(
    costs: dict[tuple[str, str], list[float]],
    sizes: dict,
    seed: int,
    scale: dict | None = None,
    reps: int = 2000,
):
    """The whole grid's cost (the stratified mean times each stratum's size, times its
    ``scale``) and its 95% stratified-bootstrap interval."""
    scale = scale or {}
    weight = {k: sizes[k] * scale.get(k, 1.0) for k in costs}
    point = sum(np.mean(costs[k]) * weight[k] for k in costs)
    rng = np.random.default_rng(seed)
    draws = [
        sum(np.mean(rng.choice(costs[k], size=len(costs[k]))) * weight[k] for k in costs) for _ in range(reps)
    ]
    return point, float(np.quantile(draws, 0.025)), float(np.quantile(draws, 0.975))


def population_correction(whole: Grid, sample: Grid) -> tuple[dict, dict]:
    """Per stratum, the model's ASHA share for its bracket in the whole grid over its share
    for the same bracket in the sample (one bracket of everything without tune.brackets),
    and those shares by bracket: (whole, sampled)."""
    tune = whole.tune
    checkpoints = whole.trials[0].checkpoints

    def shares(grid: Grid) -> dict:
        sizes: dict = {}
        for t in grid.trials:
            sizes[tune.bracket_of(t)] = sizes.get(tune.bracket_of(t), 0) + 1
        return {
            b: asha_expected_share(n, tune.grace_period, tune.reduction_factor, checkpoints)
            for b, n in sizes.items()
        }

    big, small = shares(whole), shares(sample)
    first = {stratum(t): tune.bracket_of(t) for t in sample.trials}
    return {k: big[b] / small[b] for k, b in first.items()}, {"whole": big, "sample": small}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    parser.add_argument("--fraction", type=int, default=8, help="keep 1/N of each stratum")
    parser.add_argument("--seed", type=int, default=0, help="of the sample and the bootstrap")
    parser.add_argument("--test-seed", type=int, default=1000)
    parser.add_argument("--out", type=Path, default=None, help="keep (and resume) the sweep here")
    parser.add_argument("--workers", type=int, default=None)
    args = parser.parse_args()
    whole = load_grid(GRID)
    grid, sizes = sample(whole, args.fraction, args.seed)
    with tempfile.TemporaryDirectory(prefix="qs-study-", dir="/tmp") as tmp:
        out = (args.out or Path(tmp) / "sweep").resolve()
        priced = estimate(whole, Path(tmp) / "fresh", args.workers)  # before anything ran
        t0, ru0 = time.perf_counter(), resource.getrusage(resource.RUSAGE_SELF)
        run_sweep(grid, out, workers=args.workers, echo=lambda line: None if args.json else print(line))
        wall = time.perf_counter() - t0
        ru1 = resource.getrusage(resource.RUSAGE_SELF)
        driver_cpu = (ru1.ru_utime + ru1.ru_stime) - (ru0.ru_utime + ru0.ru_stime)
        ours = {t.trial_id: t for t in grid.trials}
        con = open_readonly(out)
        try:
            trials = {
                r[0]: r[1:]
                for r in con.execute("SELECT trial_id, train_cpu_s, status FROM trials").fetchall()
                if r[0] in ours
            }
            evals = dict(
                con.execute(
                    "SELECT trial_id, sum(simulate_s + stl_s) FROM evaluations GROUP BY trial_id"
                ).fetchall()
            )
        finally:
            con.close()
        costs: dict[tuple[str, str], list[float]] = {}
        for trial_id, (train_cpu, _status) in trials.items():
            costs.setdefault(stratum(ours[trial_id]), []).append(
                (train_cpu or 0.0) + evals.get(trial_id, 0.0)
            )
        point, low, high = projection(costs, sizes, args.seed)
        reached = [len(evaluated_steps(out, t)) / ours[t].checkpoints for t in trials]
        correction, model_share = population_correction(whole, grid)
        corrected = projection(costs, sizes, args.seed, correction)
        report = build_report(out)
        quality = {}
        table = report.tables.get("pids_and_best_networks", [])
        bests = [row for row in table if row["trial_id"] in ours]
        pid2 = next((row for row in table if row["controller"].lower().startswith("pid2")), None)
        overall = select_best(bests, pid2)[0] if bests else None  # the report's rule, on validation
        for row in bests:
            spec = ours[row["trial_id"]]
            stored = {
                "trial_id": row["trial_id"],
                "checkpoint_step": row["checkpoint_step"],
                "spec_json": spec.canonical(),
            }
            test = on_test_queries(out, stored, Condition("nominal"), args.test_seed)
            quality[spec.algo] = {
                "controller": row["controller"],
                "selected_overall": row is overall,
                "test": [round(test[c], 2) for c in OK],
                "paper_best": PAPER_BEST.get(spec.algo),
                "at_or_above_paper": (
                    all(t >= p for t, p in zip((test[c] for c in OK), PAPER_BEST[spec.algo], strict=True))
                    if spec.algo in PAPER_BEST
                    else None
                ),
            }
    result = {
        "sampled": len(grid.trials),
        "of": len(whole.trials),
        "strata": {f"{a}/{c}": [len(costs.get((a, c), [])), n] for (a, c), n in sorted(sizes.items())},
        "stopped": sum(1 for _, status in trials.values() if status == "stopped"),
        "train_cpu_s": round(sum(v[0] or 0.0 for v in trials.values()), 1),
        "eval_s": round(sum(evals.get(t, 0.0) for t in trials), 1),
        "driver_cpu_s": round(driver_cpu, 1),
        "wall_s": round(wall, 1),
        "projected_cpu_hours": [round(point / 3600, 2), round(low / 3600, 2), round(high / 3600, 2)],
        "sample_share_measured": round(float(np.mean(reached)), 3),
        # the model's shares per bracket ("" without brackets), in the sample and the whole grid
        "sample_share_model": {"/".join(b): round(v, 3) for b, v in model_share["sample"].items()},
        "grid_share_model": {"/".join(b): round(v, 3) for b, v in model_share["whole"].items()},
        "projected_cpu_hours_corrected": [round(v / 3600, 2) for v in corrected],
        "dry_run_expected_cpu_hours": priced.expected_cpu_hours,
        "dry_run_upper_bound_cpu_hours": priced.cpu_hours,
        "best_per_algorithm_on_test_queries": quality,
        # the sample's best network by the report's rule, against both of the paper's best rows
        "best_overall_at_or_above_paper_sac_and_ddpg": next(
            (
                all(t >= p for row in PAPER_BEST.values() for t, p in zip(q["test"], row, strict=True))
                for q in quality.values()
                if q["selected_overall"]
            ),
            None,
        ),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
