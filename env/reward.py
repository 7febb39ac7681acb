"""The training reward, defined once: ``max(-1, -|query - (p, q, r)|_1 / (3 pi))`` after each
control step (Omega_max = pi per axis). A numba ufunc, so that the env's compiled step and
the evaluation's numpy arrays call the same function."""

from __future__ import annotations

import math

from numba import vectorize

REWARD_SCALE = 3.0 * math.pi


@vectorize(["float64(float64)"], cache=True)
def tracking_reward(l1_error):
    """The reward of an L1 rate-tracking error (rad/s), elementwise."""
    return max(-1.0, -l1_error / REWARD_SCALE)
