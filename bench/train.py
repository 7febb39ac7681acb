"""Benchmark of the environment's overhead in training: SAC steps/s on our env over SAC
steps/s on a zero-cost env with the same spaces, both measured in the same run.

Usage: ``python -m bench.train [--json] [--steps N]``; the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import SAC
from stable_baselines3.common.logger import Logger

from bench.common import report
from quadsweep.env.crazyflie_attitude import CrazyflieAttitudeEnv


class ZeroCostEnv(gym.Env):
    """The same spaces and episode length as the real env, and no work at all."""

    def __init__(self, like: gym.Env, episode_steps: int = 34):
        self.observation_space, self.action_space = like.observation_space, like.action_space
        self._obs = np.zeros(like.observation_space.shape, dtype=np.float32)
        self._k, self._n = 0, episode_steps

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._k = 0
        return self._obs.copy(), {}

    def step(self, action):
        self._k += 1
        return self._obs.copy(), 0.0, False, self._k >= self._n, {}


def sac(env: gym.Env) -> SAC:
    model = SAC(
        "MlpPolicy",
        env,
        policy_kwargs={"net_arch": [64, 64]},
        learning_starts=100,
        seed=0,
        device="cpu",
        verbose=0,
    )
    model.set_logger(Logger(None, []))  # SB3's default logger leaves an SB3-<date> dir in /tmp
    model.learn(300)  # warm-up: JIT, torch, the first updates
    return model


def segment_rate(model: SAC, steps: int) -> float:
    t0 = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    parser.add_argument("--segments", type=int, default=10)
    parser.add_argument("--steps", type=int, default=250, help="steps per segment")
    args = parser.parse_args()
    torch.set_num_threads(1)
    ours_model = sac(CrazyflieAttitudeEnv())
    zero_model = sac(ZeroCostEnv(CrazyflieAttitudeEnv()))
    # Short segments, alternating, so that both see the same machine (its speed drifts by
    # +-15% within a minute); the ratio is taken of the medians.
    ours, zero = [], []
    for _ in range(args.segments):
        ours.append(segment_rate(ours_model, args.steps))
        zero.append(segment_rate(zero_model, args.steps))
    report(
        {
            "sac_steps_per_s_our_env": round(float(np.median(ours)), 1),
            "sac_steps_per_s_zero_cost_env": round(float(np.median(zero)), 1),
            "env_overhead_ratio": round(float(np.median(ours) / np.median(zero)), 3),
            "segments": args.segments,
            "torch_threads": 1,
        },
        args.json,
    )


if __name__ == "__main__":
    main()
