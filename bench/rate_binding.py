"""Benchmark of the dry run's rate timing bound to one CPU (``quadsweep.sweep.cpus.on_one_cpu``)
against the same timing unbound: ``quadsweep.sweep.estimate.measure_rate`` on the network the dry run
times for ``grids/paper-fast.yaml`` (each algorithm's largest, 64x64x64x64, err3, nominal),
bound and unbound by turns ``--repeats`` times in one process, so each ratio is of one
machine state. On an otherwise idle machine the threads of JAX's and torch's pools spin on
the idle core when unbound, and the process's CPU clock bills it; a one-CPU trial in a sweep
has no idle core.

Usage: ``python -m bench.rate_binding [--json] [--repeats 3] [--algo td3 ...]``; the last
line is one JSON object: per algorithm, the median steps per CPU-second of each and the
median of the per-repeat ratios (bound over unbound: above 1, binding bills less CPU).
"""

from __future__ import annotations

import argparse
import statistics

from bench.common import report
from quadsweep.sweep.estimate import measure_rate
from quadsweep.sweep.grid import load_grid

GRID = "grids/paper-fast.yaml"
ALGOS = ("ppo", "sac", "td3", "ddpg")
NETWORK = (64, 64, 64, 64)


def spec_of(algo: str):
    return next(
        t
        for t in load_grid(GRID).trials
        if t.algo == algo
        and tuple(t.layers) == NETWORK
        and t.obs == "err3"
        and t.train_condition == "nominal"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--algo", action="append", choices=ALGOS, default=None)
    args = parser.parse_args()
    result: dict = {"grid": GRID, "network": "64x64x64x64 err3", "repeats": args.repeats}
    for algo in args.algo or ALGOS:
        spec = spec_of(algo)
        rates: dict[bool, list[float]] = {True: [], False: []}
        for _ in range(args.repeats):
            for bind in (True, False):
                rates[bind].append(measure_rate(spec, bind=bind))
        ratios = [b / u for b, u in zip(rates[True], rates[False], strict=True)]
        result[algo] = {
            "bound_steps_per_cpu_s": round(statistics.median(rates[True])),
            "unbound_steps_per_cpu_s": round(statistics.median(rates[False])),
            "bound_over_unbound": round(statistics.median(ratios), 2),
            "ratios": [round(r, 2) for r in ratios],
        }
        if not args.json:
            print(algo, result[algo], flush=True)
    report(result, args.json)


if __name__ == "__main__":
    main()
