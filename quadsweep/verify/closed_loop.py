"""The closed loop as quadsweep simulates it, on affine forms: an enclosure of every
trajectory of a box (:mod:`quadsweep.pipeline.box`).

What is covered is the simulator, operation for operation: :func:`quadsweep.env.rollout.rollout`
with the compiled kernels of :mod:`quadsweep.env.kernels` (nominal and motor failure: no drag,
no wind) and the controllers of :mod:`quadsweep.env.pid` and :mod:`quadsweep.env.policy`.

| the simulator's step | here |
|---|---|
| the controller, every 0.03 s | the PIDs' loops; the network's float32 observation, layers, action |
| ``rotor_omegas``: mix, ``rint``, clip, ``C1 PWM + C2`` | the same, ``rint`` and each clip enclosed |
| ``rotor_wrench``: thrust and moments | the same |
| ``rk4_step`` x 3, dt = 0.01, the command held | the same stages, the same expressions |

So the claim is about the model as quadsweep runs it, in the precision it runs in, and not
about the vehicle: the simulator's own errors (the model's parameters, the time step, what
the model leaves out) are not bounded here. A branch the box does not decide (a PID's
integral reset when the error changes sign) is the join of both.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from quadsweep.env.kernels import ARM, C1, C2, CD, CT, IX, IY, IZ, PWM_MAX, G, M
from quadsweep.env.observations import C_ERR, C_LOSS, C_PAPER_FACTOR, C_RATE, C_THRUST, observation_layout
from quadsweep.env.params import (
    CMD_LIMITS,
    CONTROL_DT,
    SIM_DT,
    SUBSTEPS,
    THRUST_MAX,
    StateIndex,
    get_preset,
    pack,
)
from quadsweep.env.pid import ALTITUDE_FORMS, RATE_GAINS
from quadsweep.errors import InputError
from quadsweep.pipeline.box import Box
from quadsweep.pipeline.checkpoint import MlpActor
from quadsweep.verify import affine as A
from quadsweep.verify.affine import Affine, Symbols

SI = StateIndex
# The observation features the verifier encloses: the rates, the errors, the previous
# thrust, motor 1's loss, and the paper's failure layout (its factor).
SUPPORTED_CODES = {*range(C_RATE, C_RATE + 3), *range(C_ERR, C_ERR + 3), C_THRUST, C_LOSS, C_PAPER_FACTOR}


class Enclosure(NamedTuple):
    """Every sample's enclosure (the state before each integration step, as the rollout
    records it) and the forms the spec's margins are computed on."""

    t: np.ndarray  # [S]
    lo: np.ndarray  # [S, 10]
    hi: np.ndarray  # [S, 10]
    rates: list[list[Affine]]  # [S][3]: p, q, r
    queries: list[list[Affine]]  # [S][3]: the query in force at each sample
    amplitude: list[Affine]  # [3]: each axis's plateau amplitude
    symbols: int


class Ops(NamedTuple):
    """The enclosures of the non-smooth operations; a mutation test swaps one out."""

    rint: Callable[[Affine], Affine] = A.rint
    clip: Callable[[Affine, float, float], Affine] = A.clip
    minimum: Callable[[Affine, Affine | float], Affine] = A.minimum
    relu: Callable[[Affine], Affine] = A.relu


SOUND = Ops()


class Loop:
    """A controller on affine forms: ``step`` is one call of the simulated controller;
    ``condense`` makes its memories' errors shared symbols (:meth:`Affine.condensed`)."""

    def condense(self) -> None:
        for name, value in vars(self).items():
            if isinstance(value, Affine):
                setattr(self, name, value.condensed())
            elif isinstance(value, list) and value and isinstance(value[0], Affine):
                setattr(self, name, [v.condensed() for v in value])
            elif isinstance(value, AltitudeLoop):
                value.integ, value.e_prev = value.integ.condensed(), value.e_prev.condensed()

    def step(self, x: list[Affine], query: list[Affine], prev_thrust: Affine, factor: Affine) -> list[Affine]:
        raise NotImplementedError


class AltitudeLoop:
    """An altitude loop (:func:`quadsweep.env.pid.altitude_pid_kernel`): PID2's (form 2),
    which PID2 and every network fly with, or PID1's code (form 1)."""

    def __init__(self, sym: Symbols, ops: Ops, form: int = 2):
        self.ops, self.form = ops, form
        self.integ, self.e_prev = Affine(sym, 0.0), Affine(sym, 0.0)

    def step(self, z: Affine) -> Affine:
        e = -z
        de = (e - self.e_prev) / CONTROL_DT
        if self.form == 2:
            self.integ = self.integ + e * CONTROL_DT
            u = 3000.0 * e + 300.0 * self.integ + 500.0 * de + 48500.0
        else:
            s = 2.0 * e - de
            self.integ = self.integ + s * CONTROL_DT
            u = 50000.0 * s + 30000.0 * self.integ + 36000.0
        self.e_prev = e
        return self.ops.clip(u, 0.0, THRUST_MAX)


class PidLoop(Loop):
    """PID1's or PID2's rate loop (:func:`quadsweep.env.pid.rate_pid_kernel`) and its own
    altitude loop, as :class:`quadsweep.env.pid.PIDController` runs them."""

    def __init__(self, name: str, sym: Symbols, ops: Ops = SOUND):
        if name not in ALTITUDE_FORMS:
            raise InputError(f"controller: {name!r}; expected pid1, pid2 or a checkpoint")
        self.gains, self.ops, self.sym = RATE_GAINS[name], ops, sym
        self.integ = [Affine(sym, 0.0) for _ in range(3)]
        self.e_prev = [Affine(sym, 0.0) for _ in range(3)]
        self.altitude = AltitudeLoop(sym, ops, ALTITUDE_FORMS[name])

    def step(self, x, query, prev_thrust, factor):
        out = [self.altitude.step(x[SI.Z])]
        for a in range(3):
            e = query[a] - x[SI.P + a]
            product = (e * self.e_prev[a]).interval()
            reset = Affine(self.sym, 0.0)
            kept = self.integ[a]
            if product.hi <= 0.0:  # the sign changes (or an error is 0) for every point
                integ = reset
            elif product.lo > 0.0:
                integ = kept
            else:
                integ = A.join(reset, kept)
            self.integ[a] = integ + e * CONTROL_DT
            kp, ki, kd = self.gains.kp[a], self.gains.ki[a], self.gains.kd[a]
            u = kp * e + ki * self.integ[a] + (kd * (e - self.e_prev[a])) / CONTROL_DT
            out.append(self.ops.clip(u, -CMD_LIMITS[a], CMD_LIMITS[a]))
            self.e_prev[a] = e
        return out


class NetworkLoop(Loop):
    """A network's attitude commands (:class:`quadsweep.env.policy.PolicyController`) with
    PID2's altitude loop."""

    def __init__(self, actor: MlpActor, obs_set: str, obs_condition: str, sym: Symbols, ops: Ops = SOUND):
        layout = observation_layout(obs_set, obs_condition)
        unsupported = sorted(set(layout.codes.tolist()) - SUPPORTED_CODES)
        if unsupported or layout.stack != 1:
            raise InputError(
                f"obs: {obs_set!r}: the verifier encloses the rates, the errors, the previous thrust and "
                "the motor loss, in one frame; expected a base set of those (err3, rates_err6, "
                "rates_err_thrust7), +failure or +paper under motor failure"
            )
        if actor.obs_dim != layout.dim:
            raise InputError(f"controller: {actor.obs_dim} inputs, but obs {obs_set!r} has {layout.dim}")
        self.actor, self.layout, self.ops, self.sym = actor, layout, ops, sym
        self.altitude = AltitudeLoop(sym, ops)

    def observe(self, x, query, prev_thrust, factor) -> list[Affine]:
        feature = {}
        for a in range(3):
            feature[C_RATE + a] = x[SI.P + a]
            feature[C_ERR + a] = query[a] - x[SI.P + a]
        feature[C_THRUST] = prev_thrust
        feature[C_PAPER_FACTOR] = factor
        feature[C_LOSS] = 1.0 - factor
        return [
            A.to_float32(self.ops.clip(feature[int(c)], float(lo), float(hi)))
            for c, lo, hi in zip(self.layout.codes, self.layout.low, self.layout.high, strict=True)
        ]

    def step(self, x, query, prev_thrust, factor):
        h = self.observe(x, query, prev_thrust, factor)
        last = len(self.actor.weights) - 1
        for i, (w, b) in enumerate(zip(self.actor.weights, self.actor.biases, strict=True)):
            h = A.dense32(h, w, b)
            if i < last:
                if self.actor.activation == "relu":
                    h = [self.ops.relu(v) for v in h]
                else:
                    h = [A.tanh32(v) for v in h]
        if self.actor.output == "tanh":
            h = [A.tanh32(v) for v in h]
        out = [self.altitude.step(x[SI.Z])]
        out += [self.ops.clip(v, -1.0, 1.0) * CMD_LIMITS[a] for a, v in enumerate(h)]
        return out


def rotor_omegas(c: list[Affine], factor: Affine, P: np.ndarray, ops: Ops) -> list[Affine]:
    """:func:`quadsweep.env.kernels.rotor_omegas`."""
    thrust, c_phi, c_theta, c_psi = c
    pwm = [
        thrust - 0.5 * c_phi - 0.5 * c_theta - c_psi,
        thrust - 0.5 * c_phi + 0.5 * c_theta + c_psi,
        thrust + 0.5 * c_phi + 0.5 * c_theta - c_psi,
        thrust + 0.5 * c_phi - 0.5 * c_theta + c_psi,
    ]
    ceilings = [factor * P[PWM_MAX], P[PWM_MAX], P[PWM_MAX], P[PWM_MAX]]
    out = []
    for p, ceiling in zip(pwm, ceilings, strict=True):
        clipped = ops.minimum(ops.clip(ops.rint(p), 0.0, np.inf), ceiling)
        out.append(P[C1] * clipped + P[C2])
    return out


def rotor_wrench(omega: list[Affine], P: np.ndarray) -> list[Affine]:
    """:func:`quadsweep.env.kernels.rotor_wrench`, its moments factored: ``-w0^2 - w1^2 + w2^2
    + w3^2`` is ``(w2 - w0)(w2 + w0) + (w3 - w1)(w3 + w1)`` in real numbers, and the factors'
    differences cancel the thrust's part of every speed, which the separate squares would
    each carry as a remainder of its own. The simulator computes the squares and sums them:
    its rounding (six operations' worth of ``u sum w_i^2``, times the coefficient) is added."""
    w0, w1, w2, w3 = omega
    sym = w0.sym
    zero = Affine(sym, 0.0)
    squares = sum(max(abs(b) for b in w.interval()) ** 2 for w in omega)
    arm = P[CT] * P[ARM]

    def factored(coefficient: float, pairs) -> Affine:
        total = None
        for hi, lo in pairs:
            term = A.multiply(hi - lo, hi + lo)
            total = term if total is None else total + term
        moment = total * coefficient
        slack = A._up(6 * A.U64 * squares * abs(coefficient))
        return Affine(sym, moment.c, moment.g, moment.e + slack)

    thrust = P[CT] * (A.square(w0) + A.square(w1) + A.square(w2) + A.square(w3))
    return [
        zero,
        zero,
        thrust,
        factored(arm, ((w2, w0), (w3, w1))),
        factored(arm, ((w1, w0), (w2, w3))),
        factored(P[CD], ((w1, w0), (w3, w2))),
    ]


def derivatives_at(x, cf, sf, ct, st, wrench, P) -> list[Affine]:
    """:func:`quadsweep.env.kernels.derivatives_at`, expression for expression."""
    u, v, w = x[SI.U], x[SI.V], x[SI.W]
    pr, qr, rr = x[SI.P], x[SI.Q], x[SI.R]
    tt = st / ct
    g, m = P[G], P[M]
    Ix, Iy, Iz = P[IX], P[IY], P[IZ]
    out = [None] * 10
    out[SI.Z] = -st * u + ct * sf * v + ct * cf * w
    out[SI.U] = rr * v - qr * w + st * g + wrench[0] / m
    out[SI.V] = -rr * u + pr * w - ct * sf * g + wrench[1] / m
    out[SI.W] = qr * u - pr * v - ct * cf * g + wrench[2] / m
    out[SI.PHI] = pr + cf * tt * rr + tt * sf * qr
    out[SI.THETA] = cf * qr - sf * rr
    out[SI.PSI] = cf / ct * rr + sf / ct * qr
    out[SI.P] = (Iy - Iz) / Ix * qr * rr + wrench[3] / Ix
    out[SI.Q] = (Iz - Ix) / Iy * pr * rr + wrench[4] / Iy
    out[SI.R] = (Ix - Iy) / Iz * pr * qr + wrench[5] / Iz
    return out


def derivatives(x, wrench, P):
    phi, theta = x[SI.PHI], x[SI.THETA]
    return derivatives_at(x, A.cos(phi), A.sin(phi), A.cos(theta), A.sin(theta), wrench, P)


def rk4_step(x: list[Affine], wrench: list[Affine], P: np.ndarray, dt: float) -> list[Affine]:
    """:func:`quadsweep.env.kernels.rk4_step` without drag (nominal and motor failure)."""
    k1 = derivatives(x, wrench, P)
    half = 0.5 * dt
    k2 = derivatives([x[i] + half * k1[i] for i in range(10)], wrench, P)
    k3 = derivatives([x[i] + half * k2[i] for i in range(10)], wrench, P)
    k4 = derivatives([x[i] + dt * k3[i] for i in range(10)], wrench, P)
    sixth = dt / 6.0
    return [x[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) for i in range(10)]


def enclose(
    make_loop: Callable[[Symbols, Ops], Loop], box: Box, ops: Ops = SOUND, capacity: int = 2048
) -> Enclosure:
    """The enclosure of every trajectory of ``box`` under the controller ``make_loop``
    builds, sample by sample, to the box's horizon."""
    sym = Symbols(capacity)
    x = [Affine.of_interval(sym, lo, hi) for lo, hi in box.initial_state]
    amplitude = [Affine.of_interval(sym, lo, hi) for lo, hi in box.amplitude]
    loss = Affine.of_interval(sym, *box.loss)
    factor = 1.0 - loss
    if box.condition == "nominal":
        factor = Affine(sym, 1.0)
    loop = make_loop(sym, ops)
    P = pack(get_preset(box.model).params)
    horizon = box.horizon
    k_steps = round(horizon / CONTROL_DT)
    n_samples = int(round(horizon / SIM_DT))
    start = round(box.plateau_start / CONTROL_DT)
    zero = Affine(sym, 0.0)
    prev_thrust = zero
    lo, hi = np.empty((n_samples, 10)), np.empty((n_samples, 10))
    rates: list[list[Affine]] = []
    queries: list[list[Affine]] = []
    for k in range(k_steps):
        query = amplitude if k >= start else [zero, zero, zero]
        commands = loop.step(x, query, prev_thrust, factor)
        omega = rotor_omegas(commands, factor, P, ops)
        wrench = rotor_wrench(omega, P)
        for s in range(SUBSTEPS):
            j = k * SUBSTEPS + s
            if j < n_samples:
                for i in range(10):
                    lo[j, i], hi[j, i] = x[i].interval()
                rates.append([x[SI.P], x[SI.Q], x[SI.R]])
                queries.append(list(query))
            x = [v.condensed() for v in rk4_step(x, wrench, P, SIM_DT)]
        prev_thrust = (commands[0] / THRUST_MAX).condensed()
        loop.condense()
    return Enclosure(SIM_DT * np.arange(n_samples), lo, hi, rates, queries, amplitude, sym.count)
