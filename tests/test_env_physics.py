"""Physics: hover, free fall, signs, failure, wind; compiled kernel vs reference vs solve_ivp."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from quadsweep.env import reference as ref
from quadsweep.env.kernels import advance_batch
from quadsweep.env.observations import CHECK_HIGH, CHECK_LOW
from quadsweep.env.params import PRESETS, CrazyflieParams, check_failure_factor, get_preset, pack

PAPER = PRESETS["paper"].params


def kernel_steps(x0, commands, factor, wind, params, n_steps, aero=None):
    """Run the compiled kernel on one quadcopter for n_steps integration steps."""
    x = np.array([x0], dtype=float)
    wind_arr = np.tile(np.asarray(wind, dtype=float), (1, n_steps, 1))
    aero = bool(np.any(wind)) if aero is None else aero
    alive, left = np.ones(1, bool), np.zeros(1, bool)
    end = np.full(1, -1)
    rec = np.empty((1, 0, 10))
    rec_cmd = np.empty((1, 0, 4))
    advance_batch(
        x,
        np.array([commands], dtype=float),
        np.array([factor]),
        aero,
        wind_arr,
        0,
        n_steps,
        0.01,
        pack(params),
        CHECK_LOW,
        CHECK_HIGH,
        rec,
        rec_cmd,
        alive,
        end,
        left,
    )
    return x[0]


def test_hover_pwm_closed_form():
    assert PAPER.hover_pwm() == pytest.approx(47365.55, abs=0.05)
    assert PAPER.hover_omega() == pytest.approx(2311.7, abs=0.05)


@pytest.mark.parametrize("preset", ["paper", "original"])
def test_one_second_hover_drifts_less_than_a_millimetre(preset):
    p = PRESETS[preset].params
    x = kernel_steps(np.zeros(10), [p.hover_pwm(), 0, 0, 0], 1.0, [0, 0, 0], p, 100)
    assert abs(x[0]) < 1e-3
    assert np.abs(x[4:]).max() < 1e-12  # balanced rotors: no rotation at all
    xr = np.zeros(10)
    for _ in range(100):
        xr = ref.integration_step(xr, [p.hover_pwm(), 0, 0, 0], 1.0, None, p)
    assert abs(xr[0]) < 1e-3


def test_free_fall_at_zero_thrust_keeps_the_idle_rotor_thrust():
    # PWM 0 still spins the rotors at C2 rad/s: the net acceleration is -g + 4 CT C2^2 / m.
    expected = -PAPER.g + 4 * PAPER.CT * PAPER.C2**2 / PAPER.m
    x = kernel_steps(np.zeros(10), [0, 0, 0, 0], 1.0, [0, 0, 0], PAPER, 10)
    assert x[3] == pytest.approx(expected * 0.1, rel=1e-9)
    assert x[0] == pytest.approx(0.5 * expected * 0.1**2, rel=1e-9)
    assert expected == pytest.approx(-9.544, abs=1e-3)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_positive_command_gives_positive_rate_acceleration(axis):
    cmd = [PAPER.hover_pwm(), 0, 0, 0]
    cmd[1 + axis] = 100.0
    x = kernel_steps(np.zeros(10), cmd, 1.0, [0, 0, 0], PAPER, 1)
    rates = x[7:10]
    assert rates[axis] > 0
    others = [a for a in range(3) if a != axis]
    assert np.abs(rates[others]).max() < 1e-9 * rates[axis]


def test_paper_arm_gives_sqrt2_more_roll_authority_than_original():
    cmd = [PAPER.hover_pwm(), 100.0, 0, 0]
    p_paper = kernel_steps(np.zeros(10), cmd, 1.0, [0, 0, 0], PAPER, 1)[7]
    p_orig = kernel_steps(np.zeros(10), cmd, 1.0, [0, 0, 0], PRESETS["original"].params, 1)[7]
    assert p_paper / p_orig == pytest.approx(math.sqrt(2), rel=1e-6)


def test_motor_failure_saturates_motor_one_and_creates_yaw():
    full = [60000.0, 0, 0, 0]
    pwm = ref.rotor_pwm(full, 0.8, PAPER)
    assert pwm[0] == pytest.approx(0.8 * 65535, abs=0.5) and np.all(pwm[1:] == 60000)
    F, Mx, My, Mz = ref.thrust_and_moments(ref.rotor_omegas(full, 0.8, PAPER), PAPER)
    assert Mz > 0 and Mx > 0 and My > 0  # motor 1 pushes -Mx, -My, -Mz when it runs
    x = kernel_steps(np.zeros(10), full, 0.8, [0, 0, 0], PAPER, 3)
    assert x[9] > 0
    healthy = kernel_steps(np.zeros(10), full, 1.0, [0, 0, 0], PAPER, 3)
    assert np.abs(healthy[7:10]).max() == 0.0
    below_ceiling = [40000.0, 10, -20, 30]
    assert np.array_equal(
        kernel_steps(np.zeros(10), below_ceiling, 0.8, [0, 0, 0], PAPER, 3),
        kernel_steps(np.zeros(10), below_ceiling, 1.0, [0, 0, 0], PAPER, 3),
    )


@pytest.mark.parametrize("psi", [0.0, math.pi / 2, -2.0])
def test_wind_along_inertial_x_pushes_a_hovering_body_toward_x(psi):
    x0 = np.zeros(10)
    x0[6] = psi
    x = kernel_steps(x0, [PAPER.hover_pwm(), 0, 0, 0], 1.0, [5.0, 0, 0], PAPER, 1)
    R = ref.rotation_matrix(x[4], x[5], x[6])
    inertial_velocity = R @ x[1:4]
    assert inertial_velocity[0] > 1e-4
    # drag moments turn the body a little, so a small cross component appears
    assert abs(inertial_velocity[1]) < 1e-2 * inertial_velocity[0]


def test_zero_wind_at_rest_gives_zero_aero_force():
    omega = ref.rotor_omegas([PAPER.hover_pwm(), 0, 0, 0], 1.0, PAPER)
    force, moment = ref.aero_force_moment(np.zeros(10), omega, np.zeros(3), PAPER)
    assert np.all(force == 0) and np.all(moment == 0)


states = st.lists(st.floats(-1.0, 1.0), min_size=10, max_size=10).map(np.array)
commands = st.tuples(st.floats(0, 60000), st.floats(-400, 400), st.floats(-400, 400), st.floats(-1000, 1000))


@settings(max_examples=200, deadline=None)
@given(
    x=states,
    cmd=commands,
    factor=st.floats(0.5, 1.0),
    wind=st.lists(st.floats(-10, 10), min_size=3, max_size=3),
    preset=st.sampled_from(["paper", "original"]),
    aero=st.booleans(),
)
def test_compiled_kernel_matches_reference(x, cmd, factor, wind, preset, aero):
    p = PRESETS[preset].params
    got = kernel_steps(x, cmd, factor, wind, p, 1, aero=aero)
    want = ref.integration_step(x, cmd, factor, np.array(wind) if aero else None, p)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-13)


@settings(max_examples=40, deadline=None)
@given(x=states, cmd=commands, wind=st.lists(st.floats(-10, 10), min_size=3, max_size=3))
def test_rk4_matches_solve_ivp(x, cmd, wind):
    omega = ref.rotor_omegas(cmd, 1.0, PAPER)
    fa, ma = ref.aero_force_moment(x, omega, np.array(wind), PAPER)
    sol = solve_ivp(
        lambda _t, y: ref.derivatives(y, omega, fa, ma, PAPER),
        (0, 0.01),
        x,
        method="DOP853",
        rtol=1e-13,
        atol=1e-13,
    )
    rk4 = ref.integration_step(x, cmd, 1.0, np.array(wind), PAPER)
    # RK4's local error over 0.01 s stays below 1e-6 of the step's change; a wrong stage
    # weight makes it first or second order, errors of 1e-4 to 1e-2 of the change.
    change = np.abs(sol.y[:, -1] - x).max()
    np.testing.assert_allclose(rk4, sol.y[:, -1], rtol=0, atol=1e-6 * change + 1e-12)


def test_rk4_is_fourth_order():
    x = np.array([0.3, 0.5, -0.2, 0.1, 0.2, -0.1, 0.4, 1.0, -2.0, 3.0])
    cmd = [41683.0, 400.0, 400.0, 993.0]
    omega = ref.rotor_omegas(cmd, 1.0, PAPER)
    zero = np.zeros(3)

    def exact(dt):
        sol = solve_ivp(
            lambda _t, y: ref.derivatives(y, omega, zero, zero, PAPER),
            (0, dt),
            x,
            method="DOP853",
            rtol=1e-13,
            atol=1e-14,
        )
        return sol.y[:, -1]

    errors = [
        np.abs(ref.integration_step(x, cmd, 1.0, None, PAPER, dt) - exact(dt)).max() for dt in (0.02, 0.01)
    ]
    assert 20 < errors[0] / errors[1] < 45  # local error O(dt^5): halving dt divides by ~32


def test_bad_parameters_are_rejected_with_the_field_name():
    with pytest.raises(ValueError, match="m must be a positive"):
        CrazyflieParams(m=0.0)
    with pytest.raises(ValueError, match="Ix must be a positive"):
        CrazyflieParams(Ix=-1.0)
    with pytest.raises(ValueError, match="expected one of paper, original"):
        get_preset("nasa")
    for bad in (0.0, 1.2, -0.5, float("nan")):
        with pytest.raises(ValueError, match=r"failure factor must be in \(0, 1\]"):
            check_failure_factor(bad)
