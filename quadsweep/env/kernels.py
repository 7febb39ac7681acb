"""Compiled (numba) physics kernels over a batch of independent quadcopters.

The same equations as :mod:`quadsweep.env.reference`, written as scalar loops over packed
parameters (:func:`quadsweep.env.params.pack`) so that numba compiles them to tight machine code.
Drag and wind are computed once per integration step from the pre-step state.

The packed-vector indices below are looked up by name in :data:`quadsweep.env.params.PACKED_FIELDS`
at import, so a field added or moved there cannot silently shift them (numba freezes
these module globals as compile-time constants).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from quadsweep.env.params import PACKED_FIELDS
from quadsweep.env.params import StateIndex as SI

_FIELD_NAMES = (
    "Ix Iy Iz m g CT CD C1 C2 h arm rotor_d pwm_max Kx Ky Kz drag_ground_velocity aero_moment_over_inertia"
)
IX, IY, IZ, M, G, CT, CD, C1, C2, H, ARM, ROTOR_D, PWM_MAX, KX, KY, KZ, DRAG_GROUND_V, AERO_OVER_I = (
    PACKED_FIELDS.index(name) for name in _FIELD_NAMES.split()
)

# Rotor i sits at angle pi/2 i + 3 pi/4 (quadsweep.env.reference.rotor_positions): constants, not trig
# per step.
_ROTOR_ANGLES = 0.5 * np.pi * np.arange(4) + 0.75 * np.pi
ROTOR_SIN, ROTOR_COS = np.sin(_ROTOR_ANGLES), np.cos(_ROTOR_ANGLES)


@njit(cache=True, error_model="numpy", inline="always")
def rotor_omegas(thrust, c_phi, c_theta, c_psi, factor, P, out):
    """Per-motor speeds from the four commands: mixing, rint, per-motor clipping, C1*PWM+C2."""
    pwm0 = thrust - 0.5 * c_phi - 0.5 * c_theta - c_psi
    pwm1 = thrust - 0.5 * c_phi + 0.5 * c_theta + c_psi
    pwm2 = thrust + 0.5 * c_phi + 0.5 * c_theta - c_psi
    pwm3 = thrust + 0.5 * c_phi - 0.5 * c_theta + c_psi
    out[0] = min(max(np.rint(pwm0), 0.0), P[PWM_MAX] * factor)
    out[1] = min(max(np.rint(pwm1), 0.0), P[PWM_MAX])
    out[2] = min(max(np.rint(pwm2), 0.0), P[PWM_MAX])
    out[3] = min(max(np.rint(pwm3), 0.0), P[PWM_MAX])
    for i in range(4):
        out[i] = P[C1] * out[i] + P[C2]


@njit(cache=True, error_model="numpy", inline="always")
def wind_in_body_at(cf, sf, ct, st, psi, wx, wy, wz):
    """R^T @ W_a, the inertial wind in the body frame (R: body to inertial, ZYX Euler), with the
    cosines and sines of phi and theta given. Still air between gusts (most of an episode)
    needs no rotation, and skipping it spares the yaw's trig."""
    if wx == 0.0 and wy == 0.0 and wz == 0.0:
        return 0.0, 0.0, 0.0
    cp, sp = math.cos(psi), math.sin(psi)
    rx = cp * ct * wx + ct * sp * wy - st * wz
    ry = (cp * st * sf - cf * sp) * wx + (cp * cf + sp * st * sf) * wy + ct * sf * wz
    rz = (sp * sf + cp * cf * st) * wx + (cf * sp * st - cp * sf) * wy + ct * cf * wz
    return rx, ry, rz


@njit(cache=True, error_model="numpy")
def wind_in_body(x, wx, wy, wz):
    """:func:`wind_in_body_at` for a state x [10]."""
    cf, sf, ct, st = math.cos(x[SI.PHI]), math.sin(x[SI.PHI]), math.cos(x[SI.THETA]), math.sin(x[SI.THETA])
    return wind_in_body_at(cf, sf, ct, st, x[SI.PSI], wx, wy, wz)


@njit(cache=True, error_model="numpy", inline="always")
def aero_force_moment(x, cf, sf, ct, st, omega, wx, wy, wz, P, fa, ma):
    """Rotor induced drag and its moment (body frame), written into fa and ma; cf, sf, ct, st
    are the cosines and sines of phi and theta of x (shared with the first RK4 stage)."""
    rx, ry, rz = wind_in_body_at(cf, sf, ct, st, x[SI.PSI], wx, wy, wz)
    # f_i = omega_i K (v_i - R^T W) with v_i = (p,q,r) x pos_i + gv (u,v,w) at rotor
    # pos_i = (px_i, py_i, h). Summed over the rotors in closed form:
    # | symbol | sum over rotors |
    # |---|---|
    # | S, X, Y | omega, omega px, omega py |
    # | XX, YY, XY | omega px^2, omega py^2, omega px py |
    # and a = the part of v_i - R^T W common to all rotors.
    d, h = P[ROTOR_D], P[H]
    pr, qr, rr = x[SI.P], x[SI.Q], x[SI.R]
    gv = P[DRAG_GROUND_V]  # 1: u, v, w enter the rotor airspeed; 0: ground speed held near 0
    S = X = Y = XX = YY = XY = 0.0
    for i in range(4):
        px, py, w = d * ROTOR_SIN[i], d * ROTOR_COS[i], omega[i]
        S += w
        X += w * px
        Y += w * py
        XX += w * px * px
        YY += w * py * py
        XY += w * px * py
    ax = qr * h + gv * x[SI.U] - rx
    ay = -pr * h + gv * x[SI.V] - ry
    az = gv * x[SI.W] - rz
    kx, ky, kz = P[KX], P[KY], P[KZ]
    fa[0] = kx * (ax * S - rr * Y)
    fa[1] = ky * (ay * S + rr * X)
    fa[2] = kz * (az * S + pr * Y - qr * X)
    ma[0] = kz * (az * Y + pr * YY - qr * XY) - h * fa[1]
    ma[1] = h * fa[0] - kz * (az * X + pr * XY - qr * XX)
    ma[2] = ky * (ay * X + rr * XX) - kx * (ax * Y - rr * YY)


@njit(cache=True, error_model="numpy")
def rotor_wrench(omega, P, out):
    """Rotor thrust and moments: out = (0, 0, F, Mx, My, Mz) in the body frame."""
    w0, w1, w2, w3 = omega[0] ** 2, omega[1] ** 2, omega[2] ** 2, omega[3] ** 2
    out[0] = 0.0
    out[1] = 0.0
    out[2] = P[CT] * (w0 + w1 + w2 + w3)
    out[3] = P[CT] * P[ARM] * (-w0 - w1 + w2 + w3)
    out[4] = P[CT] * P[ARM] * (-w0 + w1 + w2 - w3)
    out[5] = P[CD] * (-w0 + w1 - w2 + w3)


@njit(cache=True, error_model="numpy")
def derivatives(x, wrench, P, out):
    """The 10-state ODE under a body-frame wrench (Fx, Fy, Fz, Mx, My, Mz)."""
    phi, theta = x[SI.PHI], x[SI.THETA]
    derivatives_at(x, math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta), wrench, P, out)


@njit(cache=True, error_model="numpy", inline="always")
def derivatives_at(x, cf, sf, ct, st, wrench, P, out):
    """:func:`derivatives` with the cosines and sines of phi and theta given."""
    u, v, w = x[SI.U], x[SI.V], x[SI.W]
    pr, qr, rr = x[SI.P], x[SI.Q], x[SI.R]
    tt = st / ct
    g, m = P[G], P[M]
    Ix, Iy, Iz = P[IX], P[IY], P[IZ]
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


@njit(cache=True, error_model="numpy")
def rk4_step(x, omega, rotor, aero, wx, wy, wz, P, dt, work):
    """One RK4 step in place on x under the rotor wrench ``rotor`` [6]; ``work`` is a
    [7, 10] scratch array. Drag and wind act only when ``aero`` is set (the paper's nominal
    model neglects aerodynamic effects); they are computed from the pre-step state."""
    k1, k2, k3, k4, tmp, wrench, fm = work[0], work[1], work[2], work[3], work[4], work[5], work[6]
    wrench[:6] = rotor[:6]
    # The pre-step attitude's trig serves both the drag and the first stage.
    cf, sf, ct, st = math.cos(x[SI.PHI]), math.sin(x[SI.PHI]), math.cos(x[SI.THETA]), math.sin(x[SI.THETA])
    if aero:
        aero_force_moment(x, cf, sf, ct, st, omega, wx, wy, wz, P, fm[:3], fm[3:6])
        if P[AERO_OVER_I] == 0.0:
            # The original adds the raw aero moment to p', q', r': pre-multiplying by the
            # inertia cancels the division that derivatives() applies to every moment.
            fm[3] *= P[IX]
            fm[4] *= P[IY]
            fm[5] *= P[IZ]
        for i in range(6):
            wrench[i] += fm[i]
    derivatives_at(x, cf, sf, ct, st, wrench, P, k1)
    for i in range(10):
        tmp[i] = x[i] + 0.5 * dt * k1[i]
    derivatives(tmp, wrench, P, k2)
    for i in range(10):
        tmp[i] = x[i] + 0.5 * dt * k2[i]
    derivatives(tmp, wrench, P, k3)
    for i in range(10):
        tmp[i] = x[i] + dt * k3[i]
    derivatives(tmp, wrench, P, k4)
    for i in range(10):
        x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True, error_model="numpy")
def _all_finite(x):
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return False
    return True


@njit(cache=True, error_model="numpy")
def _inside(x, low, high):
    for i in range(10):
        if not (low[i] <= x[i] <= high[i]):
            return False
    return True


@njit(cache=True, error_model="numpy")
def advance_batch(
    states,
    commands,
    factors,
    aero,
    wind,
    j0,
    n_sub,
    dt,
    P,
    low,
    high,
    rec,
    rec_cmd,
    alive,
    end_step,
    left_bounds,
):
    """Hold each quadcopter's commands for n_sub integration steps starting at step j0.

    states [N, 10] (in place), commands [N, 4], factors [N], aero (apply drag and wind),
    wind [N, J, 3] (wind at each integration step). At step j < S the pre-step state and
    the commands are recorded in rec [N, S, 10] and rec_cmd [N, S, 4]; ``left_bounds[n]``
    is set when a state after a step lies outside [low, high]. A quadcopter whose state
    becomes non-finite keeps its last finite state, is marked ``alive[n] = False`` and
    ``end_step[n] = j``; later calls leave it untouched.
    """
    N = states.shape[0]
    S = rec.shape[1]
    work = np.empty((7, 10))
    omega = np.empty(4)
    rotor = np.empty(6)
    backup = np.empty(10)
    for n in range(N):
        x = states[n]
        if alive[n]:
            c = commands[n]
            rotor_omegas(c[0], c[1], c[2], c[3], factors[n], P, omega)
            rotor_wrench(omega, P, rotor)
        for s in range(n_sub):
            j = j0 + s
            if j < S:
                rec[n, j, :] = x
                rec_cmd[n, j, :] = commands[n]
            if not alive[n]:
                continue
            backup[:] = x
            rk4_step(x, omega, rotor, aero, wind[n, j, 0], wind[n, j, 1], wind[n, j, 2], P, dt, work)
            if not _all_finite(x):
                x[:] = backup
                alive[n] = False
                end_step[n] = j
            elif not _inside(x, low, high):
                left_bounds[n] = True


@njit(cache=True, error_model="numpy")
def aero_accelerations(states, commands, factors, wind, P, out):
    """The angular accelerations (rad/s^2) that drag and wind alone give each sample of a
    trace: states [N, S, 10], commands [N, S, 4], factors [N], wind [N, S, 3], out [N, S, 3]
    (as :func:`rk4_step` adds them: over the inertia, or raw where the preset says so)."""
    omega, fa, ma = np.empty(4), np.empty(3), np.empty(3)
    for n in range(states.shape[0]):
        for s in range(states.shape[1]):
            x, c = states[n, s], commands[n, s]
            rotor_omegas(c[0], c[1], c[2], c[3], factors[n], P, omega)
            phi, theta = x[SI.PHI], x[SI.THETA]
            cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
            aero_force_moment(
                x, cf, sf, ct, st, omega, wind[n, s, 0], wind[n, s, 1], wind[n, s, 2], P, fa, ma
            )
            if P[AERO_OVER_I] == 0.0:
                out[n, s, 0], out[n, s, 1], out[n, s, 2] = ma[0], ma[1], ma[2]
            else:
                out[n, s, 0], out[n, s, 1], out[n, s, 2] = ma[0] / P[IX], ma[1] / P[IY], ma[2] / P[IZ]
