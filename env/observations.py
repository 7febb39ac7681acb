"""Observation sets and the state bounds of table params1.

Observations are raw (not normalised), in the fixed order ``[p, q, r, e_p, e_q, e_r,
thrust, i_p, i_q, i_r]`` filtered by the observation set, with ``e = query - rate``,
``thrust`` the previous normalised thrust command and ``i`` the integrated error; the
condition appends the failure factor (1) or the wind direction, magnitude and body
velocities u, v, w (7).

The integrated error is integral action for a network: ``I_k = clip(I_{k-1} + e_k dt,
+-INTEGRAL_MAX)`` with ``I_{-1} = 0`` at the start of every episode (the clip is the
anti-windup), observed as ``INTEGRAL_GAIN * I`` so that its scale is the error's. The small
steady offsets on a plateau, which an error-only policy cannot see, add up in it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from env.conditions import KINDS, check_condition
from env.errors import InputError
from env.params import CONTROL_DT

OBS_SETS: dict[str, tuple[int, ...]] = {
    "err3": (3, 4, 5),
    "rates_err6": (0, 1, 2, 3, 4, 5),
    "rates_err_thrust7": (0, 1, 2, 3, 4, 5, 6),
    "err_int6": (3, 4, 5, 7, 8, 9),
}
INTEGRAL_MAX = 0.5  # rad: the anti-windup bound of the integrated rate error
INTEGRAL_GAIN = 10.0  # 1/s: the observation is 10 I, so a 0.1 s old error weighs as the error

RATE_MAX = 5 * math.pi
VEL_MAX = 30.0
Z_MIN = -1000.0
STATE_LOW = np.array(
    [
        Z_MIN,
        -VEL_MAX,
        -VEL_MAX,
        -VEL_MAX,
        -math.pi,
        -math.pi,
        -math.pi,
        -RATE_MAX,
        -RATE_MAX,
        -RATE_MAX,
    ]
)
STATE_HIGH = np.array(
    [np.inf, VEL_MAX, VEL_MAX, VEL_MAX, math.pi, math.pi, math.pi, RATE_MAX, RATE_MAX, RATE_MAX]
)
# The bounds that end a training episode or flag an evaluation one: angles never do.
_ANGLES = np.isin(np.arange(10), (4, 5, 6))
CHECK_LOW = np.where(_ANGLES, -np.inf, STATE_LOW)
CHECK_HIGH = np.where(_ANGLES, np.inf, STATE_HIGH)
# Bounds of the base features: rates, errors (query up to 0.6 rad/s minus a rate), thrust,
# integrated errors.
_ERR_MAX = RATE_MAX + 1.0
_INT_MAX = INTEGRAL_GAIN * INTEGRAL_MAX
_BASE_LOW = np.array([-RATE_MAX] * 3 + [-_ERR_MAX] * 3 + [0.0] + [-_INT_MAX] * 3)
_BASE_HIGH = np.array([RATE_MAX] * 3 + [_ERR_MAX] * 3 + [1.0] + [_INT_MAX] * 3)
_WIND_LOW = np.array([-1.0, -1.0, -1.0, 0.0, -VEL_MAX, -VEL_MAX, -VEL_MAX])
_WIND_HIGH = np.array([1.0, 1.0, 1.0, 20.0, VEL_MAX, VEL_MAX, VEL_MAX])


def check_obs_set(obs_set: str) -> str:
    if obs_set not in OBS_SETS:
        raise InputError(f"obs_set: unknown value {obs_set!r}; expected one of {', '.join(OBS_SETS)}")
    return obs_set


@njit(cache=True)
def integrate_error(state, query, integral):
    """Add this control step's error to ``integral`` [N, 3] (in place), clipped to the bound."""
    for n in range(state.shape[0]):
        for a in range(3):
            v = integral[n, a] + (query[n, a] - state[n, 7 + a]) * CONTROL_DT
            integral[n, a] = min(max(v, -INTEGRAL_MAX), INTEGRAL_MAX)


def integrate_error_reference(errors: np.ndarray) -> np.ndarray:
    """The plain definition, one episode of errors [T, 3] at a time: I_k for every k."""
    out = np.empty_like(errors, dtype=np.float64)
    acc = np.zeros(errors.shape[1])
    for k in range(errors.shape[0]):
        acc = np.clip(acc + errors[k] * CONTROL_DT, -INTEGRAL_MAX, INTEGRAL_MAX)
        out[k] = acc
    return out


def observation_bounds(obs_set: str, condition: str) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds (float32) of the observation vector."""
    idx = list(OBS_SETS[check_obs_set(obs_set)])
    low, high = [_BASE_LOW[idx]], [_BASE_HIGH[idx]]
    kind = KINDS[check_condition(condition)]
    if kind.obs_features == 1:  # the failure factor
        low.append(np.array([0.0]))
        high.append(np.array([1.0]))
    elif kind.obs_features:
        low.append(_WIND_LOW[: kind.obs_features])
        high.append(_WIND_HIGH[: kind.obs_features])
    if kind.observes_velocity:
        low.append(_WIND_LOW[4:])
        high.append(_WIND_HIGH[4:])
    return np.concatenate(low).astype(np.float32), np.concatenate(high).astype(np.float32)


@njit(cache=True)
def observation_kernel(
    state, query, prev_thrust, integral, condition_obs, features, velocity, low, high, out
):
    """Fill out [N, dim] with the observations of a batch, clipped to [low, high].

    | columns | content |
    |---|---|
    | ``[0, nf)`` | the base vector [p, q, r, e, thrust, 10 I] (10) indexed by ``features`` |
    | ``[nf, nf + k)`` | condition_obs [N, k]: failure factor (k = 1) or wind direction and magnitude (4) |
    | ``[nf + k, nf + k + 3)`` | u, v, w, when ``velocity`` is set (the wind condition) |
    """
    base = np.empty(10)
    nf = features.shape[0]
    k = condition_obs.shape[1]
    for n in range(state.shape[0]):
        for a in range(3):
            base[a] = state[n, 7 + a]
            base[3 + a] = query[n, a] - state[n, 7 + a]
        base[6] = prev_thrust[n]
        for a in range(3):
            base[7 + a] = INTEGRAL_GAIN * integral[n, a]
        for i in range(nf):
            out[n, i] = base[features[i]]
        for i in range(k):
            out[n, nf + i] = condition_obs[n, i]
        if velocity:
            for i in range(3):
                out[n, nf + k + i] = state[n, 1 + i]
        for i in range(out.shape[1]):
            out[n, i] = min(max(out[n, i], low[i]), high[i])


def build_observation(
    obs_set: str,
    condition: str,
    state: np.ndarray,
    query: np.ndarray,
    prev_thrust: np.ndarray,
    condition_obs: np.ndarray,
    integral: np.ndarray | None = None,
) -> np.ndarray:
    """Observations [N, dim] (float32) for a batch, clipped to :func:`observation_bounds`.
    ``integral`` [N, 3]: the integrated error (:func:`integrate_error`; None: zeros)."""
    low, high = observation_bounds(obs_set, condition)
    kind = KINDS[condition]
    if condition_obs.shape[1:] != (kind.obs_features,):
        raise InputError(
            f"condition_obs: expected [N, {kind.obs_features}] features for {condition}, "
            f"got shape {condition_obs.shape}"
        )
    out = np.empty((state.shape[0], low.shape[0]), dtype=np.float32)
    integral = np.zeros((state.shape[0], 3)) if integral is None else integral
    observation_kernel(
        np.ascontiguousarray(state, dtype=np.float64),
        np.ascontiguousarray(query, dtype=np.float64),
        np.ascontiguousarray(prev_thrust, dtype=np.float64),
        np.ascontiguousarray(integral, dtype=np.float64),
        np.ascontiguousarray(condition_obs, dtype=np.float64),
        np.array(OBS_SETS[obs_set], dtype=np.int64),
        kind.observes_velocity,
        low,
        high,
        out,
    )
    return out


def condition_features(condition: str, failure_factor: np.ndarray, wind_features: np.ndarray) -> np.ndarray:
    """The condition part of the observation for a layout: [N, 0], [N, 1] or [N, 4]."""
    k = KINDS[check_condition(condition)].obs_features
    if k == 1:
        return np.asarray(failure_factor, dtype=np.float64)[..., None]
    if k:
        return np.asarray(wind_features, dtype=np.float64)[..., :k]
    return np.zeros(np.shape(failure_factor) + (0,))


def out_of_bounds(state: np.ndarray) -> np.ndarray:
    """True where a state [..., 10] leaves the params1 bounds (angles excepted) or is non-finite."""
    s = np.asarray(state)
    return ~((s >= CHECK_LOW) & (s <= CHECK_HIGH)).all(axis=-1)
