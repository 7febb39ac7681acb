"""Crazyflie 2.0 physical parameters, the model's timing, and the two model presets.

Parameters are frozen dataclasses; the compiled kernels take them packed into a flat
float64 vector (:func:`pack`) whose layout is fixed by :data:`PACKED_FIELDS` (booleans
pack as 0.0 / 1.0).

:data:`MODEL_VERSION` is part of every trial's identity: bump it whenever the physics, the
disturbances or the presets change, so that old results are never mixed with new ones.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from enum import IntEnum
from typing import Literal

import numpy as np

from quadsweep.env.errors import InputError

MODEL_VERSION = 2  # 2: calibrated wind and failure, severities, the original's aero moments



class StateIndex(IntEnum):
    """The named fields of the state vector (the paper's order): altitude, the body-frame
    velocities, the Euler angles, the body rates. The compiled kernels index by these too."""

    Z = 0
    U = 1
    V = 2
    W = 3
    PHI = 4
    THETA = 5
    PSI = 6
    P = 7
    Q = 8
    R = 9


STATE_FIELDS = tuple(s.name.lower() for s in StateIndex)  # ("z", "u", ..., "r")
STATE_DIM = len(StateIndex)

# Timing, defined once: RK4 steps of SIM_DT, each command held for SUBSTEPS of them.
SIM_DT = 0.01
SUBSTEPS = 3
CONTROL_DT = 0.03  # SIM_DT * SUBSTEPS, written out so that grid times stay exact decimals

PWM_MAX = 65535.0
THRUST_MAX = 52428.0
CMD_LIMITS = (400.0, 400.0, 1000.0)  # cmd_phi, cmd_theta, cmd_psi: the action scale

GustSampler = Literal["paper", "original"]


@dataclass(frozen=True)
class CrazyflieParams:
    """Physical constants of table params2 of the paper, SI units.

    ``arm`` is the moment arm used for Mx and My; ``rotor_d`` the rotor distance used for
    the rotor positions of the aerodynamic model. The two differ in the ``original`` preset.

    Two switches of the aerodynamic model (they act only where drag is on, under ``wind``):

    - ``drag_ground_velocity``: the rotor airspeed includes the body's translational velocity
      (u, v, w). True in ``original`` (its code). False in ``paper``: the rate loop is the inner
      loop of a vehicle whose outer loop holds ground speed near zero, so the rotors see only
      their rotation and the wind. Without that, the task's unbounded ground speed (no
      velocity loop; 95th percentile about 108 m/s after 20 s) makes a drag moment of about
      83 sin(tilt) rad/s^2 against 3.8 rad/s^2 of control authority: a tumble in still air.
    - ``aero_moment_over_inertia``: the aerodynamic moments enter p', q', r' divided by the
      inertia like every other moment (True, ``paper``), or added raw (False, ``original``:
      what its code did, which is why the published wind rows look like the nominal ones).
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
    drag_ground_velocity: bool = True
    aero_moment_over_inertia: bool = True

    def __post_init__(self) -> None:
        for name in ("Ix", "Iy", "Iz", "m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"{name} must be a positive finite number, got {value!r}")
        for f in dataclasses.fields(self):
            if not math.isfinite(getattr(self, f.name)):
                raise InputError(f"{f.name} must be finite, got {getattr(self, f.name)!r}")

    def hover_omega(self) -> float:
        """Rotor speed (rad/s) at which four rotors carry the weight."""
        return math.sqrt(self.m * self.g / (4.0 * self.CT))

    def hover_pwm(self) -> float:
        """Per-motor PWM at hover (about 47,366 for m = 0.028)."""
        return (self.hover_omega() - self.C2) / self.C1

    def authority(self) -> tuple[float, float, float]:
        """The angular accelerations (rad/s^2) of the largest attitude commands at hover,
        linearised: cmd_phi c moves two motors by -c/2 and two by +c/2, so Mx = 4 CT arm
        omega_h C1 c; cmd_psi c moves all four by +-c, so Mz = 8 CD omega_h C1 c. About 3.8,
        3.8 and 2.0 rad/s^2 for ``paper``: what a controller has against a disturbance."""
        w = self.hover_omega()
        roll = 4 * self.CT * self.arm * w * self.C1 * CMD_LIMITS[0] / self.Ix
        pitch = 4 * self.CT * self.arm * w * self.C1 * CMD_LIMITS[1] / self.Iy
        yaw = 8 * self.CD * w * self.C1 * CMD_LIMITS[2] / self.Iz
        return roll, pitch, yaw


# What each parameter of a preset is (the generated presets page, docs/reference/presets.md;
# a test fails for a field without an entry).
PARAM_DOCS: dict[str, str] = {
    "Ix": "Moment of inertia about x, kg m^2.",
    "Iy": "Moment of inertia about y, kg m^2.",
    "Iz": "Moment of inertia about z, kg m^2.",
    "m": "Mass, kg.",
    "g": "Gravity, m/s^2.",
    "CT": "Thrust coefficient: a rotor's thrust is CT omega^2, N s^2.",
    "CD": "Drag-torque coefficient: a rotor's yaw torque is CD omega^2, N m s^2.",
    "C1": "PWM-to-rotor-speed slope: omega = C1 pwm + C2, rad/s per PWM unit.",
    "C2": "PWM-to-rotor-speed offset, rad/s.",
    "h": "Height of the rotors above the centre of mass (aerodynamic moments), m.",
    "arm": "Moment arm of the roll and pitch moments, m.",
    "rotor_d": "Rotor distance from the centre, for the rotor positions of the aerodynamic model, m.",
    "pwm_max": "A motor's largest PWM command.",
    "Kx": "Rotor drag coefficient along x (aerodynamic model; as in the paper's params2 table).",
    "Ky": "Rotor drag coefficient along y.",
    "Kz": "Rotor drag coefficient along z.",
    "drag_ground_velocity": "Rotor airspeed includes the ground velocity u, v, w (else only the wind).",
    "aero_moment_over_inertia": "Aerodynamic moments over the inertia (else added raw, as in the original).",
    "failure_severity": "Default severity of motor_failure: the loss of motor 1's maximum PWM.",
    "wind_severity": "Default severity of wind: the peak gust speed, m/s.",
    "gust_sampler": "How gusts are drawn: the paper's announced gusts or the original's turbulence.",
    "train_query_mode": "The training queries' distribution.",
    "failure_zero_yaw_query": "The yaw query is zeroed when the failure is observed (the original's code).",
}

PACKED_FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(CrazyflieParams))


def pack(params: CrazyflieParams) -> np.ndarray:
    """Flat float64 vector of the parameters, in :data:`PACKED_FIELDS` order, for kernels."""
    return np.array([float(getattr(params, name)) for name in PACKED_FIELDS], dtype=np.float64)


@dataclass(frozen=True)
class ModelPreset:
    """A physics model plus the disturbance and training-query conventions that go with it.

    ``failure_severity`` and ``wind_severity`` are the default severities of the two
    non-nominal conditions (see :mod:`quadsweep.env.conditions` for what a severity means)."""

    name: str
    params: CrazyflieParams
    failure_severity: float
    wind_severity: float
    gust_sampler: GustSampler
    train_query_mode: str
    failure_zero_yaw_query: bool  # the original zeroed the yaw query when failure is observed


_D = 0.046 / math.sqrt(2.0)

PRESETS: dict[str, ModelPreset] = {
    "paper": ModelPreset(
        name="paper",
        params=CrazyflieParams(h=0.005, arm=_D, rotor_d=_D, drag_ground_velocity=False),
        failure_severity=0.2,
        wind_severity=3.0,
        gust_sampler="paper",
        train_query_mode="paper",
        failure_zero_yaw_query=False,
    ),
    "original": ModelPreset(
        name="original",
        params=CrazyflieParams(
            h=0.01,
            arm=_D / math.sqrt(2.0),
            rotor_d=_D,
            drag_ground_velocity=True,
            aero_moment_over_inertia=False,
        ),
        failure_severity=0.2,
        wind_severity=10.0,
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
        raise InputError(
            f"model preset: unknown value {name!r}; expected one of {', '.join(PRESETS)}"
        ) from None


def check_failure_factor(factor: float) -> float:
    """Validate a motor-1 PWM ceiling factor, which must lie in (0, 1]."""
    if not (math.isfinite(factor) and 0.0 < factor <= 1.0):
        raise InputError(f"failure factor must be in (0, 1], got {factor!r}")
    return float(factor)
