"""PID1 and PID2: compiled loops vs reference, and step responses under both presets."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadsweep.env import reference as ref
from quadsweep.env.controllers import ControlInput
from quadsweep.env.params import CMD_LIMITS
from quadsweep.env.pid import RATE_GAINS, PIDController, make_controller
from quadsweep.env.queries import n_control_steps
from quadsweep.env.rollout import rollout, sample_disturbances


@settings(max_examples=50, deadline=None)
@given(
    name=st.sampled_from(["pid1", "pid2"]),
    errs=st.lists(st.lists(st.floats(-2, 2), min_size=3, max_size=3), min_size=1, max_size=20),
    zs=st.lists(st.floats(-5, 5), min_size=20, max_size=20),
)
def test_compiled_pid_matches_reference(name, errs, zs):
    ctl = make_controller(name)
    ctl.reset(1)
    g = RATE_GAINS[name]
    integ, e_prev = np.zeros(3), np.zeros(3)
    a_integ, a_prev = 0.0, 0.0
    form = 1 if name == "pid1" else 2
    for err, z in zip(errs, zs, strict=False):
        state = np.zeros((1, 10))
        state[0, 0] = z
        query = np.array([err])  # rates are 0, so e = query
        out = ctl(ControlInput(0.0, state, query, np.zeros(1), np.ones(1), np.zeros((1, 4))))
        want, integ, e_prev = ref.rate_pid_step(np.array(err), integ, e_prev, g.kp, g.ki, g.kd, CMD_LIMITS)
        thrust, a_integ, a_prev = ref.altitude_pid_step(z, a_integ, a_prev, form)
        np.testing.assert_allclose(out[0, 1:], want, rtol=1e-12, atol=1e-9)
        assert out[0, 0] == pytest.approx(thrust, rel=1e-12, abs=1e-9)


def roll_step_response(name: str, preset: str, horizon: float = 2.0):
    q = np.zeros((1, n_control_steps(horizon), 3))
    q[0, :, 0] = 0.2
    dist = sample_disturbances(0, 1, "nominal", preset, horizon)
    dist = dist._replace(initial_state=np.zeros((1, 10)))
    return rollout(PIDController(name), q, preset=preset, horizon=horizon, disturbances=dist)


def rise_time(trace, gamma=0.05):
    """First time |p - 0.2| < gamma * 0.2 (the observers' definition of reaching the query)."""
    inside = np.abs(trace.p[0] - 0.2) < gamma * 0.2
    return trace.t[np.argmax(inside)] if inside.any() else np.inf


# Rate loop ~ first order: p' = b u with b = 4 * 0.5 * 2 C1 omega_hover * CT * arm / Ix
# (~0.0095 rad/s^2 per PWM with the paper's arm d, ~0.0067 with d/sqrt(2)). PID2's Kp = 1000
# gives a time constant 1/(Kp b) of ~0.105 s (paper) and ~0.15 s (original): within 5% after
# about 3 time constants, the integral shortening it a little. PID1's Kp = 250 is four times
# slower, and its integral (reset at every sign change) needs about a second more.
@pytest.mark.parametrize(
    "preset, pid1_range, pid2_range",
    [("paper", (1.10, 1.30), (0.27, 0.33)), ("original", (1.15, 1.35), (0.35, 0.43))],
)
def test_roll_rate_step_response(preset, pid1_range, pid2_range):
    t1 = rise_time(roll_step_response("pid1", preset))
    t2 = rise_time(roll_step_response("pid2", preset))
    assert pid1_range[0] <= t1 <= pid1_range[1]
    assert pid2_range[0] <= t2 <= pid2_range[1]
    assert t2 < t1 / 3
    tr = roll_step_response("pid2", preset)
    assert tr.p[0].max() < 0.2 * 1.01  # PID2 does not overshoot on this step


def test_pid1_altitude_loop_is_unstable_as_in_the_original():
    from quadsweep.env.queries import sample_queries

    q = sample_queries(0, 20)
    tr = rollout(PIDController("pid1"), q, preset="original", seed=0)
    at_clip = (tr.commands[:, :, 0] >= 52428).mean()
    at_zero = (tr.commands[:, :, 0] <= 0).mean()
    assert 0.90 < at_clip < 0.97 and 0.03 < at_zero < 0.08  # reference page: ~94% / ~6%


def test_unknown_pid_is_rejected():
    with pytest.raises(ValueError, match="unknown PID 'pid3'; expected one of pid1, pid2"):
        make_controller("pid3")


@pytest.mark.parametrize("name, condition", [("pid1", "motor_failure"), ("pid2", "wind")])
def test_compiled_rollout_matches_reference_rollout(name, condition):
    from quadsweep.env.params import get_preset
    from quadsweep.env.queries import sample_queries

    q = sample_queries(5, 2, horizon=1.0)
    dist = sample_disturbances(9, 2, condition, "paper", 1.0)
    tr = rollout(PIDController(name), q, condition=condition, horizon=1.0, disturbances=dist)
    want = ref.pid_rollout(
        name,
        q,
        dist.initial_state,
        dist.failure_factor,
        dist.wind if condition == "wind" else None,
        get_preset("paper").params,
        tr.state.shape[1],
    )
    np.testing.assert_allclose(tr.state, want, rtol=1e-9, atol=1e-10)
