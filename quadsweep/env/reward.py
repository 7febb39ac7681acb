"""The training reward, defined once: ``max(-1, -|query - (p, q, r)|_1 / (3 pi))`` after each
control step (Omega_max = pi per axis). One compiled function serves the env's compiled step
(a scalar) and the evaluation's numpy arrays; numba compiles each on its first call.

An optional shaping term (``overshoot_penalty`` w, 0 by default: the paper's reward) adds
``w * sum_axes max(0, (rate - query) * d)`` to the error, with d the sign of the step that
started the current plateau (:func:`plateau_steps`): going past the target costs 1 + w
times as much as falling short of it, which is what the STL overshoot bound asks. The
``overshoot_measure`` says in what the excess is counted (:class:`OvershootMeasure`): rad/s
(``absolute``, the default), or as a share of that step (``relative``), which is how the
overshoot clause judges it (``alpha |step|``): in rad/s a 0.05 rad/s step's tolerance
(0.005 rad/s) costs next to nothing to exceed, and small steps are where the networks fail
the clause on medium queries (docs/recipes.md, "Harder queries"; measured there, the relative
measure does not buy OK overshoot).

An action-rate term (``action_rate_penalty`` c, 0 by default) adds ``c |a_t - a_(t-1)|_1``
(normalised commands, a_(-1) = 0) to the error: training under gusts, where the best action
is often a saturated one, otherwise learns a bang-bang policy that chatters everywhere
(temporal smoothness, as in CAPS, Mysore et al. 2021).

Any other reward comes from outside this layer through :class:`EpisodeReward` (the STL
reward, ``quadsweep.stl.reward.StlReward``, which the trial layer hands to the env)."""

from __future__ import annotations

import math
from enum import StrEnum
from typing import Protocol

import numpy as np
from numba import njit

REWARD_SCALE = 3.0 * math.pi
# The relative measure counts the excess in units of a 0.1 rad/s step, so that on such a step
# it is the absolute one; steps smaller than 0.01 rad/s weigh as that (at most 10x).
RELATIVE_REFERENCE_STEP = 0.1
RELATIVE_STEP_FLOOR = 0.01


class OvershootMeasure(StrEnum):
    """In what the overshoot shaping counts going past the target."""

    ABSOLUTE = "absolute"  # rad/s past it
    RELATIVE = "relative"  # rad/s past it x RELATIVE_REFERENCE_STEP / |the plateau's step|


OVERSHOOT_MEASURES = tuple(m.value for m in OvershootMeasure)


@njit(cache=True)
def tracking_reward(l1_error):
    """The reward of an L1 rate-tracking error (rad/s), a float or an array of them."""
    return np.maximum(-1.0, -l1_error / REWARD_SCALE)


def plateau_steps(query: np.ndarray, initial_rates: np.ndarray) -> np.ndarray:
    """The step that started each control step's plateau, [K, 3] from a query [K, 3]: the
    first plateau steps from the initial rates; a plateau that repeats the last value keeps
    its step (0 for a step of zero)."""
    out = np.empty_like(query, dtype=np.float64)
    out[0] = query[0] - np.asarray(initial_rates, dtype=np.float64)
    for k in range(1, query.shape[0]):
        step = query[k] - query[k - 1]
        out[k] = np.where(step != 0, step, out[k - 1])
    return out


def overshoot_weights(
    query: np.ndarray, initial_rates: np.ndarray, measure: OvershootMeasure = OvershootMeasure.ABSOLUTE
) -> np.ndarray:
    """Each control step's signed weight of the excess per axis, [K, 3], for
    :func:`overshoot_error`: the plateau's direction, over its step's size in units of
    RELATIVE_REFERENCE_STEP for the relative measure."""
    steps = plateau_steps(query, initial_rates)
    if OvershootMeasure(measure) is OvershootMeasure.ABSOLUTE:
        return np.sign(steps)
    return np.sign(steps) * RELATIVE_REFERENCE_STEP / np.maximum(np.abs(steps), RELATIVE_STEP_FLOOR)


@njit(cache=True)
def overshoot_error(rates, query, weight):
    """sum_axes max(0, (rate - query) * weight): how far the rates went past the target, the
    weight's sign saying which way is past (:func:`overshoot_weights`)."""
    total = 0.0
    for a in range(3):
        total += max(0.0, (rates[a] - query[a]) * weight[a])
    return total


class EpisodeReward(Protocol):
    """A reward the env takes from outside: told each episode's query, then asked for every
    control step's reward from the sample after it (rates and query at that sample)."""

    def reset(self, query: np.ndarray, dt: float) -> None:
        """The episode's query [K, 3] on the control grid, ``dt`` seconds apart."""

    def __call__(self, k: int, rates: np.ndarray, query: np.ndarray) -> float:
        """The reward of the step that ends at sample k."""
