"""Plain reference implementation of the Crazyflie equations, one quadcopter at a time.

Transcribes the paper's equations directly (readable, slow). The compiled batch kernels
in :mod:`quadsweep.env.kernels` must agree with it; the tests check that they do.

State ``x = [z, u, v, w, phi, theta, psi, p, q, r]``; commands ``[thrust, cmd_phi,
cmd_theta, cmd_psi]`` in PWM units; wind ``W_a`` in m/s in the inertial frame.
Sign convention: a positive ``cmd_phi`` (``cmd_theta``, ``cmd_psi``) gives ``p' > 0``
(``q' > 0``, ``r' > 0``); ``z`` points up, so ``w' = -g`` in free fall.
"""

from __future__ import annotations

import math

import numpy as np

from quadsweep.env.params import CMD_LIMITS, CONTROL_DT, SIM_DT, SUBSTEPS, THRUST_MAX, CrazyflieParams

MIXER = np.array(
    [
        [1.0, -0.5, -0.5, -1.0],
        [1.0, -0.5, 0.5, 1.0],
        [1.0, 0.5, 0.5, -1.0],
        [1.0, 0.5, -0.5, 1.0],
    ]
)
ROLL_SIGNS = np.array([-1.0, -1.0, 1.0, 1.0])
PITCH_SIGNS = np.array([-1.0, 1.0, 1.0, -1.0])
YAW_SIGNS = np.array([-1.0, 1.0, -1.0, 1.0])


def rotor_pwm(commands: np.ndarray, failure_factor: float, p: CrazyflieParams) -> np.ndarray:
    """PWM of each motor: ``rint(M @ commands)`` clipped to [0, ceiling]; motor 1 is capped
    at ``pwm_max * failure_factor``."""
    ceiling = np.full(4, p.pwm_max)
    ceiling[0] = p.pwm_max * failure_factor
    return np.clip(np.rint(MIXER @ np.asarray(commands, dtype=float)), 0.0, ceiling)


def rotor_omegas(commands: np.ndarray, failure_factor: float, p: CrazyflieParams) -> np.ndarray:
    """Rotor speeds ``omega = C1 * PWM + C2`` (rad/s)."""
    return p.C1 * rotor_pwm(commands, failure_factor, p) + p.C2


def thrust_and_moments(omega: np.ndarray, p: CrazyflieParams) -> tuple[float, float, float, float]:
    """Total thrust F and body moments (Mx, My, Mz) from the per-motor speeds."""
    w2 = omega**2
    return (
        p.CT * w2.sum(),
        p.CT * p.arm * (ROLL_SIGNS @ w2),
        p.CT * p.arm * (PITCH_SIGNS @ w2),
        p.CD * (YAW_SIGNS @ w2),
    )


def rotation_matrix(phi: float, theta: float, psi: float) -> np.ndarray:
    """Body-to-inertial rotation R of the paper (Z-Y-X Euler angles)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return np.array(
        [
            [cp * ct, cp * st * sf - cf * sp, sp * sf + cp * cf * st],
            [ct * sp, cp * cf + sp * st * sf, cf * sp * st - cp * sf],
            [-st, ct * sf, ct * cf],
        ]
    )


def rotor_positions(p: CrazyflieParams) -> np.ndarray:
    """Rotor positions [4, 3] in the body frame: ``(d sin a_i, d cos a_i, h)``,
    ``a_i = pi/2 i + 3pi/4``."""
    angles = np.pi / 2 * np.arange(4) + 3 * np.pi / 4
    return np.stack([p.rotor_d * np.sin(angles), p.rotor_d * np.cos(angles), np.full(4, p.h)], axis=1)


def aero_force_moment(
    x: np.ndarray, omega: np.ndarray, wind: np.ndarray, p: CrazyflieParams
) -> tuple[np.ndarray, np.ndarray]:
    """Rotor induced drag: ``f_i = omega_i K (v_rotor_i - R^T W_a)``; force and moment sums."""
    R = rotation_matrix(x[4], x[5], x[6])
    rel_wind = R.T @ np.asarray(wind, dtype=float)
    K = np.array([p.Kx, p.Ky, p.Kz])
    force = np.zeros(3)
    moment = np.zeros(3)
    for i, pos in enumerate(rotor_positions(p)):
        v_rotor = np.cross(x[7:10], pos) + (x[1:4] if p.drag_ground_velocity else 0.0)
        f = omega[i] * K * (v_rotor - rel_wind)
        force += f
        moment += np.cross(pos, f)
    return force, moment


def derivatives(
    x: np.ndarray,
    omega: np.ndarray,
    aero_force: np.ndarray,
    aero_moment: np.ndarray,
    p: CrazyflieParams,
) -> np.ndarray:
    """The 10-state ODE of the paper, eq. (dynamic) with the aerodynamic terms of eq. (aerodynamic);
    aerodynamic moments are divided by the inertia like the rotor moments, unless
    ``p.aero_moment_over_inertia`` is off (the original code's raw addition to p', q', r')."""
    _, u, v, w, phi, theta, _, pr, qr, rr = x
    F, Mx, My, Mz = thrust_and_moments(omega, p)
    aero_dp, aero_dq, aero_dr = (
        np.asarray(aero_moment) / (p.Ix, p.Iy, p.Iz) if p.aero_moment_over_inertia else aero_moment
    )
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st, tt = math.cos(theta), math.sin(theta), math.tan(theta)
    return np.array(
        [
            -st * u + ct * sf * v + ct * cf * w,
            rr * v - qr * w + st * p.g + aero_force[0] / p.m,
            -rr * u + pr * w - ct * sf * p.g + aero_force[1] / p.m,
            qr * u - pr * v - ct * cf * p.g + (F + aero_force[2]) / p.m,
            pr + cf * tt * rr + tt * sf * qr,
            cf * qr - sf * rr,
            cf / ct * rr + sf / ct * qr,
            (p.Iy - p.Iz) / p.Ix * qr * rr + Mx / p.Ix + aero_dp,
            (p.Iz - p.Ix) / p.Iy * pr * rr + My / p.Iy + aero_dq,
            (p.Ix - p.Iy) / p.Iz * pr * qr + Mz / p.Iz + aero_dr,
        ]
    )


def integration_step(
    x: np.ndarray,
    commands: np.ndarray,
    failure_factor: float,
    wind: np.ndarray | None,
    p: CrazyflieParams,
    dt: float = SIM_DT,
) -> np.ndarray:
    """One RK4 step of length dt. With ``wind`` given, drag and wind act, computed once from
    the pre-step state; ``wind=None`` is the nominal model without aerodynamic effects."""
    x = np.asarray(x, dtype=float)
    omega = rotor_omegas(commands, failure_factor, p)
    if wind is None:
        fa, ma = np.zeros(3), np.zeros(3)
    else:
        fa, ma = aero_force_moment(x, omega, wind, p)
    k1 = derivatives(x, omega, fa, ma, p)
    k2 = derivatives(x + dt / 2 * k1, omega, fa, ma, p)
    k3 = derivatives(x + dt / 2 * k2, omega, fa, ma, p)
    k4 = derivatives(x + dt * k3, omega, fa, ma, p)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def rate_pid_step(
    err: np.ndarray, integ: np.ndarray, e_prev: np.ndarray, kp, ki, kd, limit, dt: float = CONTROL_DT
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One rate-loop step for one quadcopter: (commands, new integral, new previous error)."""
    integ = np.where(err * e_prev <= 0, 0.0, integ) + err * dt
    u = np.asarray(kp) * err + np.asarray(ki) * integ + np.asarray(kd) * (err - e_prev) / dt
    return np.clip(u, -np.asarray(limit), np.asarray(limit)), integ, np.array(err, dtype=float)


def altitude_pid_step(
    z: float, integ: float, e_prev: float, form: int, dt: float = CONTROL_DT, thrust_max: float = THRUST_MAX
) -> tuple[float, float, float]:
    """One altitude-loop step (form 1: PID1's code, 2: PID2): (thrust, integral, error)."""
    e = -z
    de = (e - e_prev) / dt
    if form == 2:
        integ += e * dt
        u = 3000 * e + 300 * integ + 500 * de + 48500
    else:
        s = 2 * e - de
        integ += s * dt
        u = 50000 * s + 30000 * integ + 36000
    return min(max(u, 0.0), thrust_max), integ, e


def pid_rollout(
    name: str,
    queries: np.ndarray,
    initial_state: np.ndarray,
    failure_factor: np.ndarray,
    wind: np.ndarray | None,
    p: CrazyflieParams,
    n_samples: int,
) -> np.ndarray:
    """States [N, n_samples, 10] of a PID rollout, one quadcopter and one step at a time.

    The plain counterpart of :func:`quadsweep.env.rollout.rollout` for PID1/PID2: the oracle for the
    compiled path and the baseline of ``bench/env.py``.
    """
    from quadsweep.env.pid import RATE_GAINS

    g = RATE_GAINS[name]
    form = 1 if name == "pid1" else 2
    limit = CMD_LIMITS
    n, k_steps, _ = queries.shape
    out = np.empty((n, n_samples, 10))
    for i in range(n):
        x = np.array(initial_state[i], dtype=float)
        integ, e_prev = np.zeros(3), np.zeros(3)
        a_integ, a_prev = 0.0, 0.0
        for k in range(k_steps):
            rates, integ, e_prev = rate_pid_step(
                queries[i, k] - x[7:10], integ, e_prev, g.kp, g.ki, g.kd, limit
            )
            thrust, a_integ, a_prev = altitude_pid_step(x[0], a_integ, a_prev, form)
            commands = np.concatenate([[thrust], rates])
            for s in range(SUBSTEPS):
                j = SUBSTEPS * k + s
                if j < n_samples:
                    out[i, j] = x
                x = integration_step(x, commands, failure_factor[i], None if wind is None else wind[i, j], p)
    return out
