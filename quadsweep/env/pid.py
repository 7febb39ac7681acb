"""PID1 and PID2 of the paper, as the original platform ran them, vectorised over a batch.

Rate loops (both PIDs): ``e = query - rate``; the integral of an axis is reset to 0 when
``e * e_prev <= 0``; the derivative is the finite difference of e over the 0.03 s control
period; outputs are clipped to +-(400, 400, 1000).

Altitude loops (target z = 0, thrust clipped to [0, 52428], e = -z, no integral reset):
- PID2: ``3000 e + 300 int(e) + 500 de/dt + 48500``.
- PID1 (the code's form, which the published tables used): ``50000 s + 30000 int(s) + 36000``
  with ``s = 2e - de/dt``. The velocity feedback has the wrong sign, so this loop is
  unstable and its thrust mostly sits at a clip; PID1's published numbers depend on it.
Both start with a zero integral and ``e_prev = 0`` (so the first derivative is a kick).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from quadsweep.env.controllers import ControlInput
from quadsweep.env.errors import InputError
from quadsweep.env.params import CMD_LIMITS, CONTROL_DT, THRUST_MAX


@dataclass(frozen=True)
class RateGains:
    kp: tuple[float, float, float]
    ki: tuple[float, float, float]
    kd: tuple[float, float, float]


RATE_GAINS = {
    "pid1": RateGains(kp=(250.0, 250.0, 120.0), ki=(500.0, 500.0, 16.7), kd=(0.0, 0.0, 0.0)),
    "pid2": RateGains(kp=(1000.0, 1000.0, 2000.0), ki=(400.0, 400.0, 1000.0), kd=(40.0, 40.0, 100.0)),
}
ALTITUDE_FORMS = {"pid1": 1, "pid2": 2}


def _check_name(name: str) -> str:
    if name not in RATE_GAINS:
        raise InputError(f"controller: unknown PID {name!r}; expected one of {', '.join(RATE_GAINS)}")
    return name


@njit(cache=True)
def rate_pid_kernel(err, integ, e_prev, kp, ki, kd, limit, dt, out):
    """One step of the rate loop for N quadcopters; updates integ and e_prev in place."""
    for n in range(err.shape[0]):
        for a in range(3):
            e = err[n, a]
            if e * e_prev[n, a] <= 0.0:
                integ[n, a] = 0.0
            integ[n, a] += e * dt
            u = kp[a] * e + ki[a] * integ[n, a] + kd[a] * (e - e_prev[n, a]) / dt
            out[n, a] = min(max(u, -limit[a]), limit[a])
            e_prev[n, a] = e


@njit(cache=True)
def altitude_pid_kernel(z, integ, e_prev, form, dt, thrust_max, out):
    """One step of the altitude loop (form 1 = PID1's code, 2 = PID2) for N quadcopters."""
    for n in range(z.shape[0]):
        e = -z[n]
        de = (e - e_prev[n]) / dt
        if form == 2:
            integ[n] += e * dt
            u = 3000.0 * e + 300.0 * integ[n] + 500.0 * de + 48500.0
        else:
            s = 2.0 * e - de
            integ[n] += s * dt
            u = 50000.0 * s + 30000.0 * integ[n] + 36000.0
        out[n] = min(max(u, 0.0), thrust_max)
        e_prev[n] = e


class AltitudePID:
    """The altitude (thrust) loop of PID1 or PID2; fills column 0 of the commands."""

    def __init__(self, name: str = "pid2"):
        self.form = ALTITUDE_FORMS[_check_name(name)]
        self.reset(0)

    def reset(self, n: int) -> None:
        self.integ = np.zeros(n)
        self.e_prev = np.zeros(n)

    def __call__(self, inp: ControlInput) -> np.ndarray:
        out = np.zeros((inp.state.shape[0], 4))
        thrust = np.empty(inp.state.shape[0])
        altitude_pid_kernel(
            np.ascontiguousarray(inp.state[:, 0]),
            self.integ,
            self.e_prev,
            self.form,
            CONTROL_DT,
            THRUST_MAX,
            thrust,
        )
        out[:, 0] = thrust
        return out


class PIDController:
    """PID1 or PID2: rate loop on (p, q, r) plus its own altitude loop."""

    def __init__(self, name: str):
        self.name = _check_name(name)
        g = RATE_GAINS[name]
        self._kp, self._ki, self._kd = (np.array(v, dtype=float) for v in (g.kp, g.ki, g.kd))
        self._limit = np.array(CMD_LIMITS)
        self.altitude = AltitudePID(name)
        self.reset(0)

    def reset(self, n: int) -> None:
        self.integ = np.zeros((n, 3))
        self.e_prev = np.zeros((n, 3))
        self.altitude.reset(n)

    def __call__(self, inp: ControlInput) -> np.ndarray:
        out = self.altitude(inp)
        err = np.ascontiguousarray(inp.query - inp.state[:, 7:10])
        rates = np.empty((err.shape[0], 3))
        rate_pid_kernel(
            err,
            self.integ,
            self.e_prev,
            self._kp,
            self._ki,
            self._kd,
            self._limit,
            CONTROL_DT,
            rates,
        )
        out[:, 1:] = rates
        return out


def make_controller(name: str) -> PIDController:
    """``pid1`` or ``pid2``."""
    return PIDController(name)
