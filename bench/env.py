"""Benchmark of env/: one gymnasium step, the 100 x 20 s PID2 rollout (nominal and under wind,
in the same run), compiled vs reference.

Usage: ``python -m bench.env [--json]``; the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

from bench.common import best_of, report
from quadsweep.env import ENV_ID, reference
from quadsweep.env.params import get_preset
from quadsweep.env.pid import PIDController
from quadsweep.env.queries import sample_queries
from quadsweep.env.rollout import rollout, sample_disturbances


def step_us(n_steps: int = 30000, condition: str = "nominal") -> float:
    e = gym.make(ENV_ID, condition=condition).unwrapped
    e.reset(seed=0)
    action = np.zeros(3, dtype=np.float32)
    for _ in range(100):  # JIT compile outside the timing
        if any(e.step(action)[2:4]):
            e.reset()
    e.reset(seed=0)
    steps = 0
    t0 = time.perf_counter()
    while steps < n_steps:
        _, _, terminated, truncated, _ = e.step(action)
        steps += 1
        if terminated or truncated:
            e.reset()
    return (time.perf_counter() - t0) / steps * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    parser.add_argument("--reference-episodes", type=int, default=10)
    args = parser.parse_args()

    queries = sample_queries(0, 100)
    rollout(PIDController("pid2"), queries[:2])  # compile
    rollout(PIDController("pid2"), queries[:2], condition="wind")
    # Interleaved, so that the machine's drift from one minute to the next hits both alike.
    pairs = [
        (
            best_of(lambda: rollout(PIDController("pid2"), queries), 1),
            best_of(lambda: rollout(PIDController("pid2"), queries, condition="wind"), 1),
        )
        for _ in range(9)
    ]
    t_rollout, t_wind = min(p[0] for p in pairs), min(p[1] for p in pairs)

    n_ref = args.reference_episodes
    dist = sample_disturbances(0, n_ref, "nominal")
    params = get_preset("paper").params
    t_ref = best_of(
        lambda: reference.pid_rollout(
            "pid2", queries[:n_ref], dist.initial_state, dist.failure_factor, None, params, 2000
        ),
        1,
    )
    t_fast = best_of(lambda: rollout(PIDController("pid2"), queries[:n_ref], disturbances=dist), 5)
    steps = [(step_us(10000), step_us(10000, "wind")) for _ in range(3)]
    step_nominal, step_wind = min(s[0] for s in steps), min(s[1] for s in steps)
    result = {
        "step_us": round(step_nominal, 2),
        "step_wind_us": round(step_wind, 2),
        "step_wind_over_nominal": round(step_wind / step_nominal, 3),
        "rollout_pid2_100x20s_s": round(t_rollout, 4),
        "rollout_wind_100x20s_s": round(t_wind, 4),
        "rollout_wind_over_nominal": round(t_wind / t_rollout, 3),
        "rollout_reference_ratio": round(t_ref / t_fast, 1),
        "reference_episodes": n_ref,
        "original_platform_100x20s_s": 44.6,
        "speedup_vs_original": round(44.6 / t_rollout, 1),
    }
    report(result, args.json)


if __name__ == "__main__":
    main()
