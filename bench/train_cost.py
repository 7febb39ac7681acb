"""Benchmark of what a recipe's training costs, its recipes side by side: for each ``--grid``,
one trial's full training (its first ``--algo`` trial, or the one ``GRID:TRIAL_ID`` names,
for its own ``total_steps``) in a fresh process bound to a CPU of its own, as a sweep's trial runs
(``bench/training_run.py``), ``--concurrent`` of them at once, the grids by turns
``--repeats`` times. A machine whose speed drifts 2x from one minute to the next moves the
CPU-seconds of separate runs apart; by turns, each grid's runs meet the same machine
states, and so the ratios between grids are of one run.

Usage: ``python -m bench.train_cost --grid A --grid B ... [--json] [--algo td3]
[--repeats 2] [--concurrent 2]``; the last line is one JSON object: per grid, the median
training CPU-s and wall s of its runs and each run's, and the median over turns of each
grid's CPU over the first grid's.
"""

from __future__ import annotations

import argparse
import statistics

from bench import training_run
from bench.common import report


def run_at_once(grid: str, algo: str, concurrent: int) -> list[dict]:
    path, _, trial = grid.partition(":")
    command = training_run.command(path, trial=trial or None, algo=algo, bind=True)
    return training_run.run_at_once(command, concurrent)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    parser.add_argument("--grid", action="append", required=True)
    parser.add_argument("--algo", default="td3")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--concurrent", type=int, default=2)
    args = parser.parse_args()
    runs: dict[str, list[list[dict]]] = {g: [] for g in args.grid}
    for turn in range(args.repeats):
        for grid in args.grid:
            runs[grid].append(run_at_once(grid, args.algo, args.concurrent))
            if not args.json:
                print(turn, grid, [round(r["cpu_s"], 1) for r in runs[grid][-1]], flush=True)
    first = args.grid[0]
    result: dict = {"algo": args.algo, "repeats": args.repeats, "concurrent": args.concurrent, "grids": {}}
    for grid, turns in runs.items():
        flat = [r for t in turns for r in t]
        per_turn = [
            statistics.median(r["cpu_s"] for r in t) / statistics.median(r["cpu_s"] for r in f)
            for t, f in zip(turns, runs[first], strict=True)
        ]
        result["grids"][grid] = {
            "steps": flat[0]["steps"],
            "cpu_s": round(statistics.median(r["cpu_s"] for r in flat), 1),
            "wall_s": round(statistics.median(r["wall_s"] for r in flat), 1),
            "cpu_s_runs": [round(r["cpu_s"], 1) for r in flat],
            "cpu_over_first": round(statistics.median(per_turn), 3),
        }
    report(result, args.json)


if __name__ == "__main__":
    main()
