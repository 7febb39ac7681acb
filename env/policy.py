"""The policy adapter: a learned attitude policy as a :class:`env.controllers.Controller`."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from env.conditions import check_condition
from env.controllers import ControlInput, Controller
from env.errors import InputError
from env.observations import build_observation, check_obs_set, condition_features, integrate_error
from env.params import CMD_LIMITS
from env.pid import AltitudePID

PolicyFn = Callable[[np.ndarray], np.ndarray]


class PolicyController:
    """A learned attitude policy plus an altitude loop for the thrust.

    ``policy`` maps observations [N, obs_dim] (float32) to actions [N, 3] in [-1, 1], which
    are scaled by (400, 400, 1000). ``obs_condition`` is the condition the policy was trained
    under: it fixes the observation layout, whatever condition it is tested under (a
    failure-aware policy sees factor 1.0 when nominal, a wind-aware one zero wind). Thrust
    comes from ``altitude`` (PID2's loop by default, as on the original platform).
    """

    def __init__(
        self,
        policy: PolicyFn,
        obs_set: str,
        obs_condition: str = "nominal",
        altitude: Controller | None = None,
    ):
        self.policy = policy
        self.obs_set = check_obs_set(obs_set)
        self.obs_condition = check_condition(obs_condition)
        self.altitude = altitude if altitude is not None else AltitudePID("pid2")
        self.reset(1)

    def reset(self, n: int) -> None:
        self.altitude.reset(n)
        self._integral = np.zeros((n, 3))  # the integrated error of err_int6, per episode

    def __call__(self, inp: ControlInput) -> np.ndarray:
        integrate_error(np.ascontiguousarray(inp.state), np.ascontiguousarray(inp.query), self._integral)
        obs = build_observation(
            self.obs_set,
            self.obs_condition,
            inp.state,
            inp.query,
            inp.prev_thrust,
            condition_features(self.obs_condition, inp.failure_factor, inp.wind_features),
            self._integral,
        )
        action = np.asarray(self.policy(obs), dtype=np.float64)
        if action.shape != (obs.shape[0], 3):
            raise InputError(f"policy output: expected shape {(obs.shape[0], 3)}, got {action.shape}")
        out = self.altitude(inp)
        out[:, 1:] = np.clip(action, -1.0, 1.0) * np.asarray(CMD_LIMITS)
        return out
