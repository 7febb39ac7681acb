"""Benchmark of the sweep: per-trial orchestration overhead (Ray start, trial start, ingest)
for a grid of tiny trials, and the speed-up of the same 4-trial grid with 2 workers over 1.

Usage: ``python -m bench.sweep [--json]``; the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.common import report
from quadsweep.store.database import ingest, open_readonly
from quadsweep.sweep.grid import parse_grid
from quadsweep.sweep.orchestrate import run_sweep
from quadsweep.sweep.runtime import ray_runtime


def grid(name: str, steps: int, seeds: int, queries: int) -> dict:
    return {
        "name": name,
        "axes": {"algo": ["td3"], "layers": [[16, 16]], "seed": list(range(seeds))},
        "total_steps": steps,
        "checkpoints": 1,
        "hyperparams": {"td3": {"learning_starts": 100}},
        "eval": {"queries": queries},
    }


BURN = "x = 0\nfor i in range(10_000_000):\n    x += i * i\n"


def _burn_processes(n: int) -> float:
    """Wall time of n fresh Python processes each doing the same pure-Python work at once."""
    t0 = time.perf_counter()
    procs = [subprocess.Popen([sys.executable, "-c", BURN]) for _ in range(n)]
    for p in procs:
        p.wait()
    return time.perf_counter() - t0


def machine_parallel_ceiling() -> float:
    """Twice the work on 2 processes vs 1: the best speed-up this machine gives right now
    (its 2 vCPUs do not always deliver two cores' worth)."""
    return 2 * _burn_processes(1) / _burn_processes(2)


def timed_sweep(spec: dict, out: Path, workers: int) -> float:
    t0 = time.perf_counter()
    summary = run_sweep(parse_grid(spec), out, workers=workers, echo=lambda _: None)
    assert summary.ok, summary
    return time.perf_counter() - t0


def trial_seconds(out: Path) -> float:
    con = open_readonly(out)
    (total,) = con.execute("SELECT sum(epoch(finished_at) - epoch(started_at)) FROM trials").fetchall()[0]
    con.close()
    return float(total)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    parser.add_argument("--steps", type=int, default=3000, help="training steps of a speed-up trial")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="qs-bench-") as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        with ray_runtime(tmp / "ray-only", 1, None):
            pass
        ray_start_s = time.perf_counter() - t0

        n_tiny = 6
        tiny_wall = timed_sweep(grid("tiny", 100, n_tiny, 2), tmp / "tiny", workers=1)
        inside = trial_seconds(tmp / "tiny")
        t0 = time.perf_counter()
        ingest(tmp / "tiny")
        ingest_s = time.perf_counter() - t0
        overhead = (tiny_wall - ray_start_s - inside) / n_tiny

        four = grid("four", args.steps, 4, 20)
        ceiling_before = machine_parallel_ceiling()
        one = timed_sweep(four, tmp / "one", workers=1)
        two = timed_sweep(four, tmp / "two", workers=2)
        ceiling = (ceiling_before + machine_parallel_ceiling()) / 2
    report(
        {
            "ray_start_s": round(ray_start_s, 2),
            "tiny_trials": n_tiny,
            "tiny_sweep_s": round(tiny_wall, 2),
            "per_trial_overhead_s": round(overhead, 2),
            "ingest_noop_s": round(ingest_s, 3),
            "four_trials_1_worker_s": round(one, 1),
            "four_trials_2_workers_s": round(two, 1),
            "speedup_2_over_1": round(one / two, 2),
            "speedup_excluding_ray_start": round((one - ray_start_s) / (two - ray_start_s), 2),
            "machine_parallel_ceiling": round(ceiling, 2),
        },
        args.json,
    )


if __name__ == "__main__":
    main()
