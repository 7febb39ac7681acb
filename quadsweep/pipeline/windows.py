"""What training episodes visit, beside what evaluation does: one controller flies a trial's
training env (fresh episodes, or windows of flights: :mod:`quadsweep.env.crazyflie_attitude`) and the
evaluation's episodes under the same condition, and the shares of control steps at the
physics' limits (:func:`quadsweep.pipeline.evaluate.saturation_shares`: the thrust at its cap, motor 1
at its ceiling, wind beyond the commands' authority) are set side by side.

A training distribution that never meets a limit cannot teach a policy what to do there:
fresh 1 s episodes never bring the altitude loop to its cap (0.0% of their steps under PID2),
while PID2's 20 s evaluation episodes spend about 40% of theirs at it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from quadsweep.env.allocation import fly
from quadsweep.env.conditions import KINDS
from quadsweep.env.controllers import Controller
from quadsweep.env.crazyflie_attitude import CrazyflieAttitudeEnv
from quadsweep.env.params import CMD_LIMITS
from quadsweep.pipeline.evaluate import regenerate_trace, saturation, saturation_shares
from quadsweep.pipeline.spec import EvalSpec


class TrainingSamples(NamedTuple):
    """The control steps of a run of training episodes, one row per episode."""

    states: np.ndarray  # [E, K, 10] the state before each step
    commands: np.ndarray  # [E, K, 4] the PWM commands of the step, after the allocation
    wind: np.ndarray  # [E, K, 3] the inertial wind at the step's first integration step
    failure_factor: np.ndarray  # [E]
    condition: list[str]  # [E] the condition each episode was drawn under


def fly_training_env(
    env: CrazyflieAttitudeEnv, controller: Controller, episodes: int, seed: int
) -> TrainingSamples:
    """``controller`` flies ``episodes`` training episodes of ``env`` from ``reset(seed=seed)``.
    Its memory (integrators) starts afresh with each flight, as an evaluation episode's does:
    at every episode when ``env`` has no flights."""
    scale = np.asarray(CMD_LIMITS)
    k = env.episode_steps
    states, commands, wind = (np.full((episodes, k, d), np.nan) for d in (10, 4, 3))
    factor = np.empty(episodes)
    conditions = []
    for e in range(episodes):
        _, info = env.reset(seed=seed) if e == 0 else env.reset()
        if info.get("window", 0) == 0:
            controller.reset(1)
        factor[e] = info["failure_factor"]
        conditions.append(info["condition"])
        for step in range(k):
            inp = env.control_input()
            action = controller(inp)[0, 1:] / scale
            _, _, terminated, truncated, _ = env.step(action)
            states[e, step], commands[e, step], wind[e, step] = inp.state[0], env.commands(), inp.wind[0]
            if terminated or truncated:
                break
    return TrainingSamples(states, commands, wind, factor, conditions)


def training_shares(samples: TrainingSamples, model: str, condition: str) -> dict[str, float]:
    """The saturation shares of the training steps drawn under ``condition`` (an episode cut
    short by a termination counts the steps it had)."""
    mine = np.array([c == condition for c in samples.condition])
    flown = ~np.isnan(samples.states[mine, :, 0])  # [E', K]
    factor = np.repeat(samples.failure_factor[mine], flown.sum(axis=1))  # one row per flown step
    return saturation_shares(
        samples.commands[mine][flown][:, None],
        samples.states[mine][flown][:, None],
        factor,
        samples.wind[mine][flown][:, None],
        model,
        KINDS[condition].aero,
    )


def evaluation_shares(
    controller: Controller, spec: EvalSpec, condition: str, model: str, allocation: str = "mixer"
) -> dict[str, float]:
    """The same shares over the evaluation's episodes of ``condition`` (at its default
    severity), ``controller`` flying with ``allocation``."""
    trace = regenerate_trace(fly(controller, allocation, model), spec, condition, model)
    return saturation(trace, model, KINDS[condition].aero)
