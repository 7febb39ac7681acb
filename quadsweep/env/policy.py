"""The policy adapter: a learned attitude policy as a :class:`quadsweep.env.controllers.Controller`."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from quadsweep.env.controllers import ControlInput, Controller
from quadsweep.env.errors import InputError
from quadsweep.env.observations import (
    FrameStack,
    build_observation,
    check_obs_set,
    integrate_error,
    observation_layout,
)
from quadsweep.env.params import CMD_LIMITS, get_preset
from quadsweep.env.pid import AltitudePID

PolicyFn = Callable[[np.ndarray], np.ndarray]


class PolicyController:
    """A learned attitude policy plus an altitude loop for the thrust.

    ``policy`` maps observations [N, obs_dim] (float32) to actions [N, 3] in [-1, 1], which
    are scaled by (400, 400, 1000). ``obs_set`` fixes what it observes whatever condition it
    is tested under (:mod:`quadsweep.env.observations`: a failure-aware policy sees no loss when nominal,
    a wind-aware one calm air); ``obs_condition``, the condition it was trained under, is read
    only by the paper's layouts (``+paper``), and ``model`` gives the drag's dependence on
    ground speed to the ``wind`` features. Thrust comes from ``altitude`` (PID2's loop by
    default, as on the original platform).
    """

    def __init__(
        self,
        policy: PolicyFn,
        obs_set: str,
        obs_condition: str = "nominal",
        altitude: Controller | None = None,
        model: str = "paper",
    ):
        self.policy = policy
        self.obs_set = check_obs_set(obs_set, model)
        self.obs_condition = obs_condition
        self.layout = observation_layout(obs_set, obs_condition)
        self._ground = float(get_preset(model).params.drag_ground_velocity)
        self.altitude = altitude if altitude is not None else AltitudePID("pid2")
        self.reset(1)

    def reset(self, n: int) -> None:
        self.altitude.reset(n)
        self._integral = np.zeros((n, 3))  # the integrated error of err_int6, per episode
        self._prev_cmd = np.zeros((n, 3))  # what +cmd observes: the last action, clipped
        self._stack = FrameStack(self.layout.stack)  # what +stackK observes

    def __call__(self, inp: ControlInput) -> np.ndarray:
        integrate_error(np.ascontiguousarray(inp.state), np.ascontiguousarray(inp.query), self._integral)
        obs = build_observation(
            self.layout,
            inp.state,
            inp.query,
            inp.prev_thrust,
            self._integral,
            inp.failure_factor,
            inp.wind_features,
            inp.wind,
            self._ground,
            self._prev_cmd,
        )
        obs = self._stack(obs)
        action = np.asarray(self.policy(obs), dtype=np.float64)
        if action.shape != (obs.shape[0], 3):
            raise InputError(f"policy output: expected shape {(obs.shape[0], 3)}, got {action.shape}")
        out = self.altitude(inp)
        self._prev_cmd = np.clip(action, -1.0, 1.0)
        out[:, 1:] = self._prev_cmd * np.asarray(CMD_LIMITS)
        return out
