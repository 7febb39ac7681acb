"""The training reward, defined once: ``max(-1, -|query - (p, q, r)|_1 / (3 pi))`` after each
control step (Omega_max = pi per axis). One compiled function serves the env's compiled step
(a scalar) and the evaluation's numpy arrays; numba compiles each on its first call."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

REWARD_SCALE = 3.0 * math.pi


@njit(cache=True)
def tracking_reward(l1_error):
    """The reward of an L1 rate-tracking error (rad/s), a float or an array of them."""
    return np.maximum(-1.0, -l1_error / REWARD_SCALE)
