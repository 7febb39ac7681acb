"""Control allocation (quadsweep.env.allocation): the desaturated commands against a plain mixer, the
env's allocation against the batch evaluation's, nothing changed while motor 1 is healthy,
and the allocation as part of a trial's (and a baseline's) identity."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadsweep.env import ENV_ID
from quadsweep.env.allocation import Allocated, desaturate
from quadsweep.env.params import CMD_LIMITS, THRUST_MAX, get_preset
from quadsweep.env.pid import PIDController
from quadsweep.env.policy import PolicyController
from quadsweep.env.queries import n_control_steps, sample_queries
from quadsweep.env.reference import rotor_pwm
from quadsweep.env.rollout import rollout, sample_disturbances
from quadsweep.errors import input_errors
from quadsweep.pipeline.spec import TrialSpec
from quadsweep.sweep.grid import parse_grid

PARAMS = get_preset("paper").params


def mixed(cmd: np.ndarray) -> np.ndarray:
    """The mixer's four rows, unclipped (the plain definition, quadsweep.env.kernels.rotor_omegas)."""
    t, phi, theta, psi = cmd
    return np.array(
        [
            t - 0.5 * phi - 0.5 * theta - psi,
            t - 0.5 * phi + 0.5 * theta + psi,
            t + 0.5 * phi + 0.5 * theta - psi,
            t + 0.5 * phi - 0.5 * theta + psi,
        ]
    )


@settings(max_examples=300, deadline=None)
@given(
    thrust=st.floats(30_000.0, THRUST_MAX),
    command=st.tuples(*(st.floats(-lim, lim) for lim in CMD_LIMITS)),
    factor=st.floats(0.75, 1.0),
)
def test_desaturated_commands_give_the_motors_the_commanded_differences(thrust, command, factor):
    cmd = np.array([[thrust, *command]])
    out = cmd.copy()
    desaturate(out, np.array([factor]), PARAMS.pwm_max)
    wanted = mixed(cmd[0])  # what a healthy vehicle's motors would get
    ceiling = factor * PARAMS.pwm_max
    if wanted[0] <= ceiling:
        np.testing.assert_array_equal(out, cmd)  # motor 1 not capped: nothing changes
        return
    got = rotor_pwm(out[0], factor, PARAMS)  # the plain mixer, rint and clip included
    assert got[0] == pytest.approx(ceiling, abs=1.0)
    shift = wanted[0] - ceiling
    # the others make motor 1's share: every motor's PWM is the healthy one less the excess,
    # so every difference between motors (what the moments follow) is the commanded one
    np.testing.assert_allclose(got[1:], np.clip(wanted[1:] - shift, 0, PARAMS.pwm_max), atol=1.0)
    np.testing.assert_allclose(np.diff(got), np.diff(wanted), atol=2.0)


class WobblingPolicy:
    """Tracks the errors, plus a wobble of the commands, so that whenever the altitude loop is
    at its cap (the vehicle tilts and sinks), half of the steps ask more of motor 1 than its
    ceiling allows. One call per control step; ``step`` counts them."""

    def __init__(self):
        self.step = 0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        self.step += 1
        wobble = 0.6 * np.sin(0.7 * self.step + np.arange(3))
        return np.clip(np.tanh(2.0 * obs[:, :3]) + wobble, -1.0, 1.0)


def _env_states(allocation: str, seed: int):
    """One 3 s episode of the env under the default motor failure: every state after a control
    step, the initial state, motor 1's factor and the query."""
    e = gym.make(
        ENV_ID, obs_set="err3", condition="motor_failure", episode_s=3.0, allocation=allocation
    ).unwrapped
    obs, _ = e.reset(seed=seed)
    policy = WobblingPolicy()
    x0, factor = e._state.copy(), e._factor.copy()
    query = e._query[: n_control_steps(3.0)][None]
    states, done = [], False
    while not done:
        obs, _, terminated, truncated, _ = e.step(policy(obs[None])[0])
        states.append(e._state[0].copy())
        done = terminated or truncated
    return states, x0, factor, query


def test_the_envs_allocation_is_the_batch_evaluations():
    states, x0, factor, query = _env_states("desaturate", 0)
    dist = sample_disturbances(0, 1, "motor_failure", horizon=3.0)
    dist = dist._replace(initial_state=x0, failure_factor=factor)
    ctl = Allocated(PolicyController(WobblingPolicy(), "err3"), "desaturate", PARAMS.pwm_max)
    tr = rollout(ctl, query, "motor_failure", horizon=3.0, disturbances=dist)
    # the rollout records the state before each integration step: sample 3k+3 is after step k
    after = tr.state[0, 3::3]
    assert len(after) >= 90
    np.testing.assert_allclose(after, np.array(states[: len(after)]), rtol=1e-12, atol=1e-9)
    # and the allocation acted: the same episode on the plain mixer goes elsewhere
    plain = _env_states("mixer", 0)[0]
    assert not np.allclose(np.array(plain), np.array(states))


@pytest.mark.parametrize("condition", ["nominal", "wind"])
def test_desaturate_changes_nothing_while_motor_1_is_healthy(condition):
    q = sample_queries(3, 30)
    plain = rollout(PIDController("pid2"), q, condition, "paper", seed=3)
    allocated = rollout(
        Allocated(PIDController("pid2"), "desaturate", PARAMS.pwm_max), q, condition, "paper", seed=3
    )
    np.testing.assert_array_equal(plain.state, allocated.state)


def test_the_allocation_is_the_vehicles_part_of_every_id_and_bad_names_are_refused():
    plain = TrialSpec(algo="td3")
    assert "allocation" not in plain.canonical()  # old trials keep their ids
    assert TrialSpec(algo="td3", allocation="desaturate").trial_id != plain.trial_id
    grid = parse_grid(
        {"name": "a", "axes": {"algo": ["td3"]}, "allocation": "desaturate", "baselines": ["pid2"]}
    )
    assert {t.allocation for t in grid.all_trials} == {"desaturate"}
    assert grid.baselines[0].trial_id != TrialSpec(algo="pid2").trial_id  # a PID on another vehicle
    with pytest.raises(
        input_errors(), match=r"^allocation: unknown value 'ideal'; expected one of mixer, desaturate$"
    ):
        parse_grid({"name": "a", "axes": {"algo": ["td3"]}, "allocation": "ideal"})
    with pytest.raises(input_errors(), match=r"^allocation: unknown allocation 'ideal'"):
        gym.make(ENV_ID, allocation="ideal")
