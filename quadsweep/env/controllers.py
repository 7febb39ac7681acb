"""The controller protocol shared by PIDs and learned policies (:mod:`quadsweep.env.pid`,
:mod:`quadsweep.env.policy`), and what a controller sees.

A controller maps a batch of :class:`ControlInput` (one row per quadcopter) to a batch of
commands ``[thrust, cmd_phi, cmd_theta, cmd_psi]`` in PWM units; it is called once per
0.03 s control step.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np


class ControlInput(NamedTuple):
    """What a controller sees at one control step, batched over N quadcopters."""

    t: float
    state: np.ndarray  # [N, 10]
    query: np.ndarray  # [N, 3] target rates (p, q, r)
    prev_thrust: np.ndarray  # [N] previous normalised thrust command in [0, 1]
    failure_factor: np.ndarray  # [N] motor-1 PWM ceiling factor (1.0: healthy)
    wind_features: np.ndarray  # [N, 4] the gust sampler's wind direction and magnitude (zeros: no wind)
    wind: np.ndarray | None = None  # [N, 3] inertial wind at this step's first integration step


@runtime_checkable
class Controller(Protocol):
    """Anything that acts: PIDs and networks alike."""

    def reset(self, n: int) -> None:
        """Start n new episodes (zero integrators and memories)."""

    def __call__(self, inp: ControlInput) -> np.ndarray:
        """Commands [N, 4] in PWM units for this control step."""
