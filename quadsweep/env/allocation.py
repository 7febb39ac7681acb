"""Control allocation: how the attitude commands reach the four motors when one is capped.

The Crazyflie's mixer (:func:`~quadsweep.env.kernels.rotor_omegas`) maps (thrust, c_phi, c_theta, c_psi)
to four PWMs and clips each to its motor's range. Under motor failure motor 1's ceiling is
``factor * 65,535``; at the default loss (0.2) that equals the altitude loop's thrust cap
(52,428), so whenever the loop asks full thrust, every command that asks more of motor 1 is
clipped away and its share of the moment is lost: for PID2 and every network alike.

| allocation | what reaches the motors |
|---|---|
| ``mixer`` | the commands as given (the original platform; the default) |
| ``desaturate`` | the commands shifted so that the moment motor 1 cannot make is made by the other three |

Why the shift works: the moments are the motors' differences, so adding the same PWM ``x``
to all four motors changes the thrust by ``4x`` and no moment. When motor 1's mixed PWM is
``s > 0`` above its ceiling, the motors that make the commanded moments with motor 1 at its
ceiling are the mixed ones minus ``s`` each. The commands that mix to those (motor 1's own
PWM then lies ``3s`` higher still, and is clipped to its ceiling) are

    c_phi - 2 s,   c_theta - 2 s,   c_psi - s

(the mixer's rows, :func:`~quadsweep.env.kernels.rotor_omegas`: motor 1 is
``T - c_phi/2 - c_theta/2 - c_psi``).
The motors' PWM differences, which the moments follow (to first order: a rotor's thrust
goes with the square of its speed), are then exactly the commanded ones, for 4s less PWM in
all, as long as the other three motors stay within their range (they do at the default
loss: the loop's cap leaves them 13,107 PWM of headroom). A healthy motor 1 (``factor`` 1)
never saturates below the loop's cap plus the largest commands, so ``desaturate`` changes
nothing nominal or under wind. It is what a flight stack's mixer does (PX4's
desaturation), given the fault: like the ``+failure`` observation, it assumes the loss is
known.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from quadsweep.env.controllers import Controller
from quadsweep.env.params import get_preset

ALLOCATIONS: tuple[str, ...] = ("mixer", "desaturate")
ALLOCATION_CODES = {name: i for i, name in enumerate(ALLOCATIONS)}


@njit(cache=True, inline="always")
def desaturate_row(cmd, n, factor, pwm_max):
    """Shift row ``n`` of ``cmd`` [N, 4] (thrust, c_phi, c_theta, c_psi) in place so that
    motor 1's excess over ``factor * pwm_max`` is made by the other three motors."""
    excess = cmd[n, 0] - 0.5 * cmd[n, 1] - 0.5 * cmd[n, 2] - cmd[n, 3] - factor * pwm_max
    if excess > 0.0:
        cmd[n, 1] -= 2.0 * excess
        cmd[n, 2] -= 2.0 * excess
        cmd[n, 3] -= excess


@njit(cache=True)
def desaturate(cmd, factor, pwm_max):
    """:func:`desaturate_row` for every row of ``cmd`` [N, 4], ``factor`` [N]."""
    for n in range(cmd.shape[0]):
        desaturate_row(cmd, n, factor[n], pwm_max)


def check_allocation(name: object, field: str = "allocation") -> str:
    from quadsweep.env.errors import InputError

    if name not in ALLOCATIONS:
        raise InputError(f"{field}: unknown allocation {name!r}; expected one of {', '.join(ALLOCATIONS)}")
    return name  # type: ignore[return-value]


def fly(controller: Controller, allocation: str, model: str) -> Controller:
    """``controller`` on a vehicle of ``model`` whose commands go through ``allocation``
    (itself on the plain mixer)."""
    if check_allocation(allocation) == "mixer":
        return controller
    return Allocated(controller, allocation, get_preset(model).params.pwm_max)


class Allocated:
    """A controller whose commands go through an allocation before the motors (the batch
    evaluation's twin of the env's ``allocation``)."""

    def __init__(self, controller, allocation: str, pwm_max: float):
        self.controller = controller
        self.allocation = check_allocation(allocation)
        self.pwm_max = float(pwm_max)

    def reset(self, n: int) -> None:
        self.controller.reset(n)

    def __call__(self, inp) -> np.ndarray:
        cmd = np.array(self.controller(inp), dtype=np.float64)
        if self.allocation == "desaturate":
            desaturate(cmd, np.ascontiguousarray(inp.failure_factor, dtype=np.float64), self.pwm_max)
        return cmd
