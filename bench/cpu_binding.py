"""Benchmark of a trial bound to a CPU of its own (``quadsweep.sweep.cpus.claimed_cpus``, what
``sweep run`` does on its embedded runtime) against the same trial unbound: the training of
one trial of ``--grid`` (default ``docs/experiments/one-cpu-minute/grid.yaml``, its first ``--algo`` trial)
for ``--steps`` env steps (``bench/training_run.py``), ``--concurrent`` runs at once
(default 2: a sweep's two trials on a 2-core machine), each in a fresh process (JAX sizes
its pools when it starts, so binding must come first), bound and unbound by turns
``--repeats`` times, so each ratio is of one machine state. Measured per run: the training's
process CPU and wall time as a trial bills them (``quadsweep.pipeline.train.train``,
checkpoint work excluded), the threads the process ended with, and a hash of the trained
parameters (the two must train the same network, bit for bit).

Usage: ``python -m bench.cpu_binding [--json] [--grid G] [--algo td3] [--steps 96000]
[--repeats 3] [--concurrent 2] [--hyperparams '{"gradient_steps": 16}']``; the last line is
one JSON object: the medians of each and of the per-repeat ratios (unbound over bound: above
1, binding bills less).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics

from bench import training_run
from bench.common import report


def run(args: argparse.Namespace, bind: bool) -> list[dict]:
    """``--concurrent`` training runs at once, bound or not; their results."""
    command = training_run.command(
        args.grid, algo=args.algo, steps=args.steps, hyperparams=args.hyperparams, bind=bind
    )
    return training_run.run_at_once(command, args.concurrent)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    parser.add_argument("--grid", default="docs/experiments/one-cpu-minute/grid.yaml")
    parser.add_argument("--algo", default="td3")
    parser.add_argument("--steps", type=int, default=96000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--concurrent", type=int, default=2, help="runs at once, as a sweep's trials")
    parser.add_argument("--hyperparams", default="{}", help="JSON, over the trial's own")
    args = parser.parse_args()
    runs: dict[str, list[dict]] = {"bound": [], "unbound": []}
    for _ in range(args.repeats):
        for bind in (True, False):
            kind = "bound" if bind else "unbound"
            runs[kind] += run(args, bind)
            if not args.json:
                print(kind, runs[kind][-args.concurrent :], flush=True)
    result: dict = {
        "grid": args.grid,
        "algo": args.algo,
        "steps": args.steps,
        "hyperparams": json.loads(args.hyperparams),
        "repeats": args.repeats,
        "concurrent": args.concurrent,
        "cpus": os.cpu_count(),
    }
    for kind, done in runs.items():
        result[kind] = {
            "cpu_s": round(statistics.median(r["cpu_s"] for r in done), 2),
            "wall_s": round(statistics.median(r["wall_s"] for r in done), 2),
            "threads": statistics.median(r["threads"] for r in done),
        }
    for clock in ("cpu_s", "wall_s"):
        ratios = [u[clock] / b[clock] for b, u in zip(runs["bound"], runs["unbound"], strict=True)]
        result[f"unbound_over_bound_{clock}"] = round(statistics.median(ratios), 3)
    result["same_parameters"] = len({r["params"] for kind in runs.values() for r in kind}) == 1
    report(result, args.json)


if __name__ == "__main__":
    main()
