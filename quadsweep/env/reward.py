"""The training reward, defined once: ``max(-1, -|query - (p, q, r)|_1 / (3 pi))`` after each
control step (Omega_max = pi per axis). One compiled function serves the env's compiled step
(a scalar) and the evaluation's numpy arrays; numba compiles each on its first call.

An optional shaping term (``overshoot_penalty`` w, 0 by default: the paper's reward) adds
``w * sum_axes max(0, (rate - query) * d)`` to the error, with d the sign of the step that
started the current plateau (:func:`plateau_directions`): going past the target costs 1 + w
times as much as falling short of it, which is what the STL overshoot bound asks.

An action-rate term (``action_rate_penalty`` c, 0 by default) adds ``c |a_t - a_(t-1)|_1``
(normalised commands, a_(-1) = 0) to the error: training under gusts, where the best action
is often a saturated one, otherwise learns a bang-bang policy that chatters everywhere
(temporal smoothness, as in CAPS, Mysore et al. 2021).

Any other reward comes from outside this layer through :class:`EpisodeReward` (the STL
reward, ``quadsweep.stl.reward.StlReward``, which the trial layer hands to the env)."""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
from numba import njit

REWARD_SCALE = 3.0 * math.pi


@njit(cache=True)
def tracking_reward(l1_error):
    """The reward of an L1 rate-tracking error (rad/s), a float or an array of them."""
    return np.maximum(-1.0, -l1_error / REWARD_SCALE)


def plateau_directions(query: np.ndarray, initial_rates: np.ndarray) -> np.ndarray:
    """The sign of the step that started each control step's plateau, [K, 3] from a query
    [K, 3]: the first plateau steps from the initial rates; a plateau that repeats the last
    value keeps its sign (0 for a step of zero)."""
    out = np.empty_like(query, dtype=np.float64)
    out[0] = np.sign(query[0] - np.asarray(initial_rates, dtype=np.float64))
    for k in range(1, query.shape[0]):
        step = query[k] - query[k - 1]
        out[k] = np.where(step != 0, np.sign(step), out[k - 1])
    return out


@njit(cache=True)
def overshoot_error(rates, query, direction):
    """sum_axes max(0, (rate - query) * direction): how far the rates went past the target."""
    total = 0.0
    for a in range(3):
        total += max(0.0, (rates[a] - query[a]) * direction[a])
    return total


class EpisodeReward(Protocol):
    """A reward the env takes from outside: told each episode's query, then asked for every
    control step's reward from the sample after it (rates and query at that sample)."""

    def reset(self, query: np.ndarray, dt: float) -> None:
        """The episode's query [K, 3] on the control grid, ``dt`` seconds apart."""

    def __call__(self, k: int, rates: np.ndarray, query: np.ndarray) -> float:
        """The reward of the step that ends at sample k."""
