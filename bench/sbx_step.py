"""Benchmark of the fast SBX policies (``quadsweep.pipeline.sbx_rollout``) against SBX's own: training
steps per CPU-second of each algorithm at ``grids/paper-fast.yaml``'s settings (nominal,
64x64, err3, its hyperparameters), the two alternated ``--repeats`` times in one process, so
the ratio is of one machine state. Each pair's networks are compared too: the same numbers
to the bit, or the benchmark fails.

Usage: ``python -m bench.sbx_step [--json] [--repeats 3] [--algo ppo ...]``; the last line
is one JSON object: per algorithm, the median steps per CPU-second of each and the median of
the per-repeat ratios.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from bench.common import report

os.environ.setdefault(  # one thread, as a trial of one CPU runs (quadsweep.pipeline.trial)
    "XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
)

import jax
import numpy as np
import torch
from stable_baselines3.common.logger import Logger

from quadsweep.pipeline.model import build_model
from quadsweep.pipeline.train import make_env
from quadsweep.sweep.grid import load_grid

GRID = "grids/paper-fast.yaml"
ALGOS = ("ppo", "sac", "td3", "ddpg")


def spec_of(algo: str):
    grid = load_grid(GRID)
    return next(
        t
        for t in grid.trials
        if t.algo == algo
        and tuple(t.layers) == (64, 64)
        and t.obs == "err3"
        and t.train_condition == "nominal"
    )


def timed(spec, fast: bool) -> tuple[float, np.ndarray]:
    """Steps per CPU-second over ``spec``'s steps after a warm-up (PPO: 2 rollouts, then 3;
    off-policy: 2,000 steps, then 4,000), and the actor's parameters at the end."""
    model = build_model(spec, make_env(spec), fast=fast)
    model.set_logger(Logger(None, []))
    rollout = int(model.n_steps) if spec.algo == "ppo" else 0
    warmup, steps = (2 * rollout, 3 * rollout) if rollout else (2_000, 4_000)
    model.learn(warmup)
    t0 = time.process_time()
    model.learn(steps, reset_num_timesteps=False)
    rate = steps / (time.process_time() - t0)
    leaves = jax.tree_util.tree_leaves(model.policy.actor_state.params)
    return rate, np.concatenate([np.asarray(x).ravel() for x in leaves])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--algo", action="append", choices=ALGOS, default=None)
    args = parser.parse_args()
    torch.set_num_threads(1)
    result: dict = {"grid": GRID, "network": "64x64 err3", "repeats": args.repeats}
    for algo in args.algo or ALGOS:
        spec = spec_of(algo)
        rates: dict[bool, list[float]] = {False: [], True: []}
        for _ in range(args.repeats):
            actors = {}
            for fast in (False, True):
                rate, actors[fast] = timed(spec, fast)
                rates[fast].append(rate)
            if not np.array_equal(actors[False], actors[True]):
                raise SystemExit(f"{algo}: the fast policy trained another network than SBX's")
        ratios = [f / r for f, r in zip(rates[True], rates[False], strict=True)]
        result[algo] = {
            "sbx_steps_per_cpu_s": round(statistics.median(rates[False])),
            "fast_steps_per_cpu_s": round(statistics.median(rates[True])),
            "fast_over_sbx": round(statistics.median(ratios), 2),
            "ratios": [round(r, 2) for r in ratios],
            "identical": True,
        }
        if not args.json:
            print(algo, result[algo], flush=True)
    report(result, args.json)


if __name__ == "__main__":
    main()
