"""The gymnasium env's control step as one compiled pure function: the altitude loop, the
policy's normalised commands through the allocation, the physics' substeps, the reward and
the next observation, on the env's named state arrays (``CrazyflieAttitudeEnv.step`` holds
the state; this computes the step)."""

from __future__ import annotations

import numpy as np
from numba import njit

from quadsweep.env.allocation import desaturate_row
from quadsweep.env.kernels import PWM_MAX, advance_batch
from quadsweep.env.observations import CHECK_HIGH, CHECK_LOW, integrate_error, observation_kernel
from quadsweep.env.params import CONTROL_DT, SIM_DT, SUBSTEPS, THRUST_MAX
from quadsweep.env.pid import altitude_pid_kernel
from quadsweep.env.reward import overshoot_error, tracking_reward

NO_RECORD = np.empty((1, 0, 10)), np.empty((1, 0, 4))  # record nothing: the env keeps no trace


@njit(cache=True)
def control_step(
    state,
    action,
    scale,
    query,
    overshoot_weight,
    penalty,
    rate_penalty,
    next_query,
    next_gust,
    next_wind,
    ground,
    prev_cmd,
    alt,
    thrust,
    integral,
    factor,
    aero,
    wind,
    j0,
    P,
    codes,
    obs_low,
    obs_high,
    obs,
    cmd,
    flags,
    allocate,
    rec,
    rec_cmd,
):
    """One control step of one quadcopter: altitude loop, allocation, 3 RK4 steps, reward,
    observation.

    flags [2] (bool, in/out): alive, left bounds; ``allocate``: the allocation's code
    (quadsweep.env.allocation: 0 the mixer as is, 1 desaturate); returns the reward."""
    altitude_pid_kernel(state[:, 0], alt[0:1], alt[1:2], 2, CONTROL_DT, THRUST_MAX, thrust)
    cmd[0, 0] = thrust[0]
    change = 0.0  # |a_t - a_{t-1}|_1 of the normalised commands
    for a in range(3):
        new = min(max(action[a], -1.0), 1.0)
        change += abs(new - prev_cmd[0, a])
        prev_cmd[0, a] = new
        cmd[0, 1 + a] = new * scale[a]
    if allocate == 1:
        desaturate_row(cmd, 0, factor[0], P[PWM_MAX])
    thrust[0] = thrust[0] / THRUST_MAX
    end = np.empty(1, dtype=np.int64)
    advance_batch(
        state,
        cmd,
        factor,
        aero,
        wind,
        j0,
        SUBSTEPS,
        SIM_DT,
        P,
        CHECK_LOW,
        CHECK_HIGH,
        rec,
        rec_cmd,
        flags[0:1],
        end,
        flags[1:2],
    )
    err = 0.0
    for a in range(3):
        err += abs(query[a] - state[0, 7 + a])
    if penalty > 0.0:
        err += penalty * overshoot_error(state[0, 7:10], query, overshoot_weight)
    err += rate_penalty * change
    integrate_error(state, next_query, integral)
    observation_kernel(
        state,
        next_query,
        thrust,
        integral,
        factor,
        next_gust,
        next_wind,
        ground,
        prev_cmd,
        codes,
        obs_low,
        obs_high,
        obs,
    )
    return tracking_reward(err)
