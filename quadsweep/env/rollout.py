"""Batch rollout: N full-length episodes of any controller under one condition.

Each control step (0.03 s) calls the controller once for the whole batch, then the
compiled kernel integrates 3 RK4 steps of 0.01 s. The trace records time and state at
every integration step, before the step (2000 samples for 20 s), with the query and the
commands in force. Evaluation episodes always run their full length; a quadcopter whose
state becomes non-finite is frozen at its last finite state and flagged (``diverged``),
and one that leaves the params1 bounds is flagged (``left_bounds``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from quadsweep.env.conditions import KINDS, Condition, check_condition, episode_rng, sample_episode
from quadsweep.env.controllers import ControlInput, Controller
from quadsweep.env.errors import InputError
from quadsweep.env.kernels import advance_batch
from quadsweep.env.observations import CHECK_HIGH, CHECK_LOW
from quadsweep.env.params import CONTROL_DT, SIM_DT, SUBSTEPS, THRUST_MAX, get_preset, pack
from quadsweep.env.queries import n_control_steps


class Trace(NamedTuple):
    """Trace arrays of N episodes with S samples each (0.01 s apart)."""

    t: np.ndarray  # [S]
    p: np.ndarray  # [N, S]
    q: np.ndarray  # [N, S]
    r: np.ndarray  # [N, S]
    query: np.ndarray  # [N, S, 3]
    commands: np.ndarray  # [N, S, 4] thrust, cmd_phi, cmd_theta, cmd_psi (PWM units)
    state: np.ndarray  # [N, S, 10]
    wind: np.ndarray  # [N, S, 3] absolute wind, inertial frame
    failure_factor: np.ndarray  # [N]
    diverged: np.ndarray  # [N] bool: state became non-finite
    end_step: np.ndarray  # [N] integration step at which it diverged, -1 if never
    left_bounds: np.ndarray  # [N] bool: left the params1 bounds at some sample


class Disturbances(NamedTuple):
    initial_state: np.ndarray  # [N, 10]
    failure_factor: np.ndarray  # [N]
    wind: np.ndarray  # [N, J, 3] wind at each integration step
    wind_features: np.ndarray  # [N, K, 4] wind direction and magnitude per control step


def sample_disturbances(
    seed: int,
    n: int,
    condition: str,
    preset: str = "paper",
    horizon: float = 20.0,
    severity: float | None = None,
) -> Disturbances:
    """Initial states, failure factors and wind for n episodes; episode i draws from
    :func:`quadsweep.env.conditions.episode_rng` ``(seed, i)``. ``severity`` None: the preset's default."""
    model = get_preset(preset)
    sev = Condition(condition, severity).resolved(model)
    k = n_control_steps(horizon)
    j = k * SUBSTEPS
    x0, factor = np.empty((n, 10)), np.empty(n)
    wind = np.zeros((n, j, 3))
    feats = np.zeros((n, k, 4))  # what ControlInput carries: zeros unless there is wind
    for i in range(n):
        episode = sample_episode(episode_rng(seed, i), condition, sev, model, k, j, wind[i], feats[i])
        x0[i], factor[i] = episode.initial_state, episode.failure_factor
    return Disturbances(x0, factor, wind, feats)


def rollout(
    controller: Controller,
    queries: np.ndarray,
    condition: str = "nominal",
    preset: str = "paper",
    seed: int = 0,
    horizon: float = 20.0,
    disturbances: Disturbances | None = None,
    severity: float | None = None,
) -> Trace:
    """Run ``len(queries)`` episodes; ``queries`` is [N, control steps, 3] (rad/s)."""
    queries = np.asarray(queries, dtype=np.float64)
    k_steps = n_control_steps(horizon)
    if queries.ndim != 3 or queries.shape[1:] != (k_steps, 3):
        raise InputError(
            f"queries: expected shape [N, {k_steps}, 3] for a {horizon} s episode, got {queries.shape}"
        )
    n = queries.shape[0]
    dist = disturbances or sample_disturbances(seed, n, condition, preset, horizon, severity)
    P = pack(get_preset(preset).params)
    n_samples = int(round(horizon / SIM_DT))
    states = np.ascontiguousarray(dist.initial_state, dtype=np.float64).copy()
    rec = np.empty((n, n_samples, 10))
    commands = np.empty((n, n_samples, 4))
    alive = np.ones(n, dtype=np.bool_)
    left_bounds = np.zeros(n, dtype=np.bool_)
    end_step = np.full(n, -1, dtype=np.int64)
    aero = KINDS[check_condition(condition)].aero
    prev_thrust = np.zeros(n)
    controller.reset(n)
    for k in range(k_steps):
        inp = ControlInput(
            k * CONTROL_DT,
            states,
            queries[:, k],
            prev_thrust,
            dist.failure_factor,
            dist.wind_features[:, k],
            dist.wind[:, k * SUBSTEPS],
        )
        cmd = np.ascontiguousarray(controller(inp), dtype=np.float64)
        advance_batch(
            states,
            cmd,
            dist.failure_factor,
            aero,
            dist.wind,
            k * SUBSTEPS,
            SUBSTEPS,
            SIM_DT,
            P,
            CHECK_LOW,
            CHECK_HIGH,
            rec,
            commands,
            alive,
            end_step,
            left_bounds,
        )
        prev_thrust = cmd[:, 0] / THRUST_MAX
    return Trace(
        t=SIM_DT * np.arange(n_samples),
        p=rec[:, :, 7],
        q=rec[:, :, 8],
        r=rec[:, :, 9],
        query=np.repeat(queries, SUBSTEPS, axis=1)[:, :n_samples],
        commands=commands,
        state=rec,
        wind=dist.wind[:, :n_samples],
        failure_factor=dist.failure_factor,
        diverged=~alive,
        end_step=end_step,
        left_bounds=left_bounds,
    )
