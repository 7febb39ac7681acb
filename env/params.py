"""Crazyflie 2.0 physical parameters and the two model presets (``paper``, ``original``).

Parameters are frozen dataclasses; the compiled kernels take them packed into a flat
float64 vector (:func:`pack`) whose layout is fixed by :data:`PACKED_FIELDS`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

PWM_MAX = 65535.0
THRUST_MAX = 52428.0
CMD_LIMITS = (400.0, 400.0, 1000.0)  # cmd_phi, cmd_theta, cmd_psi: the action scale

GustSampler = Literal["paper", "original"]


@dataclass(frozen=True)
class CrazyflieParams:
    """Physical constants of table params2 of the paper, SI units.

    ``arm`` is the moment arm used for Mx and My; ``rotor_d`` the rotor distance used for
    the rotor positions of the aerodynamic model. The two differ in the ``original`` preset.
    """

    Ix: float = 1.657171e-5
    Iy: float = 1.6655602e-5
    Iz: float = 2.9261652e-5
    m: float = 0.028
    g: float = 9.81
    CT: float = 1.285e-8
    CD: float = 7.645e-11
    C1: float = 0.04076521
    C2: float = 380.8359
    h: float = 0.005
    arm: float = 0.046 / math.sqrt(2.0)
    rotor_d: float = 0.046 / math.sqrt(2.0)
    pwm_max: float = PWM_MAX
    Kx: float = -9.1785e-7
    Ky: float = -9.1785e-7
    Kz: float = -10.311e-7

    def __post_init__(self) -> None:
        for name in ("Ix", "Iy", "Iz", "m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")
        for f in dataclasses.fields(self):
            if not math.isfinite(getattr(self, f.name)):
                raise ValueError(f"{f.name} must be finite, got {getattr(self, f.name)!r}")

    def hover_omega(self) -> float:
        """Rotor speed (rad/s) at which four rotors carry the weight."""
        return math.sqrt(self.m * self.g / (4.0 * self.CT))

    def hover_pwm(self) -> float:
        """Per-motor PWM at hover (about 47,366 for m = 0.028)."""
        return (self.hover_omega() - self.C2) / self.C1


PACKED_FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(CrazyflieParams))


def pack(params: CrazyflieParams) -> np.ndarray:
    """Flat float64 vector of the parameters, in :data:`PACKED_FIELDS` order, for kernels."""
    return np.array([getattr(params, name) for name in PACKED_FIELDS], dtype=np.float64)


@dataclass(frozen=True)
class ModelPreset:
    """A physics model plus the disturbance and training-query conventions that go with it."""

    name: str
    params: CrazyflieParams
    failure_range: tuple[float, float]  # factor sampled uniformly in [lo, hi] per episode
    gust_sampler: GustSampler
    train_query_mode: str
    failure_zero_yaw_query: bool  # the original zeroed the yaw query when failure is observed

    def __post_init__(self) -> None:
        lo, hi = self.failure_range
        if not (0.0 < lo <= hi <= 1.0):
            raise ValueError(f"failure_range must satisfy 0 < lo <= hi <= 1, got {self.failure_range}")


_D = 0.046 / math.sqrt(2.0)

PRESETS: dict[str, ModelPreset] = {
    "paper": ModelPreset(
        name="paper",
        params=CrazyflieParams(h=0.005, arm=_D, rotor_d=_D),
        failure_range=(0.8, 1.0),
        gust_sampler="paper",
        train_query_mode="paper",
        failure_zero_yaw_query=False,
    ),
    "original": ModelPreset(
        name="original",
        params=CrazyflieParams(h=0.01, arm=_D / math.sqrt(2.0), rotor_d=_D),
        failure_range=(0.8, 0.8),
        gust_sampler="original",
        train_query_mode="original",
        failure_zero_yaw_query=True,
    ),
}


def get_preset(name: str) -> ModelPreset:
    """The named model preset; ``ValueError`` naming the allowed ones otherwise."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(
            f"model preset: unknown value {name!r}; expected one of {', '.join(PRESETS)}"
        ) from None


def check_failure_factor(factor: float) -> float:
    """Validate a motor-1 PWM ceiling factor, which must lie in (0, 1]."""
    if not (math.isfinite(factor) and 0.0 < factor <= 1.0):
        raise ValueError(f"failure factor must be in (0, 1], got {factor!r}")
    return float(factor)
