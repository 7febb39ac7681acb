"""Batch rollout and the gymnasium environment: shapes, seeds, flags, agreement, bad input."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from quadsweep.env import ENV_ID
from quadsweep.env.controllers import Controller
from quadsweep.env.observations import (
    INTEGRAL_GAIN,
    INTEGRAL_MAX,
    OBS_SETS,
    build_observation,
    integrate_error_reference,
    observation_bounds,
    observation_layout,
)
from quadsweep.env.pid import PIDController
from quadsweep.env.policy import PolicyController
from quadsweep.env.queries import n_control_steps, sample_queries
from quadsweep.env.reward import plateau_steps
from quadsweep.env.rollout import rollout, sample_disturbances


def linear_policy(obs: np.ndarray) -> np.ndarray:
    """A deterministic policy on err3 observations: proportional to the rate errors."""
    return np.tanh(2.0 * obs[:, :3])


def test_trace_shapes_and_determinism():
    q = sample_queries(1, 5)
    a = rollout(PIDController("pid2"), q, condition="wind", seed=3)
    b = rollout(PIDController("pid2"), q, condition="wind", seed=3)
    assert a.p.shape == (5, 2000) and a.state.shape == (5, 2000, 10)
    assert a.query.shape == (5, 2000, 3) and a.commands.shape == (5, 2000, 4)
    assert a.wind.shape == (5, 2000, 3) and a.t[-1] == pytest.approx(19.99)
    assert np.array_equal(a.state, b.state)
    assert np.array_equal(a.query[:, ::3], q)
    assert np.abs(a.wind).max() > 0.5
    c = rollout(PIDController("pid2"), q, condition="wind", seed=4)
    assert not np.array_equal(a.state, c.state)


@pytest.mark.parametrize("preset", ["original", "paper"])
def test_motor_failure_factor_is_one_minus_the_severity(preset):
    q = sample_queries(0, 5, horizon=1.0)
    default = rollout(PIDController("pid2"), q, condition="motor_failure", preset=preset, horizon=1.0)
    np.testing.assert_allclose(default.failure_factor, 0.8)  # the default severity 0.2
    harsh = rollout(
        PIDController("pid2"), q, condition="motor_failure", preset=preset, horizon=1.0, severity=0.25
    )
    np.testing.assert_allclose(harsh.failure_factor, 0.75)


def test_pid2_tracks_evaluation_queries_better_than_pid1():
    q = sample_queries(0, 20)
    e1 = rollout(PIDController("pid1"), q, preset="original")
    e2 = rollout(PIDController("pid2"), q, preset="original")
    err1 = np.abs(e1.p - e1.query[..., 0]).mean()
    err2 = np.abs(e2.p - e2.query[..., 0]).mean()
    assert err2 < 0.5 * err1


def test_nonfinite_state_is_flagged_not_propagated():
    q = sample_queries(0, 2, horizon=1.0)
    dist = sample_disturbances(0, 2, "nominal", horizon=1.0)
    x0 = dist.initial_state.copy()
    x0[1, 3] = 1e308  # w overflows to inf on the first step
    tr = rollout(PIDController("pid2"), q, horizon=1.0, disturbances=dist._replace(initial_state=x0))
    assert list(tr.diverged) == [False, True]
    assert tr.end_step[1] == 0 and tr.end_step[0] == -1
    assert np.isfinite(tr.state[1]).all()


def test_leaving_the_bounds_is_flagged():
    q = sample_queries(0, 2, horizon=1.0)
    dist = sample_disturbances(0, 2, "nominal", horizon=1.0)
    x0 = dist.initial_state.copy()
    x0[0, 7] = 20.0  # p beyond 5 pi
    tr = rollout(PIDController("pid2"), q, horizon=1.0, disturbances=dist._replace(initial_state=x0))
    assert list(tr.left_bounds) == [True, False]


def test_policy_controller_in_rollout_agrees_with_gym_env():
    e = gym.make(ENV_ID, obs_set="err3").unwrapped
    obs, _ = e.reset(seed=11)
    n = n_control_steps(1.0)
    query = e._query[:n][None]
    dist = sample_disturbances(0, 1, "nominal", horizon=1.0)
    dist = dist._replace(initial_state=e._state.copy())
    states = []
    done = False
    while not done:
        obs, _, terminated, truncated, _ = e.step(linear_policy(obs[None])[0])
        states.append(e._state[0].copy())
        done = terminated or truncated
    tr = rollout(PolicyController(linear_policy, "err3"), query, horizon=1.0, disturbances=dist)
    # the rollout records the state before each integration step: sample 3k+3 is after step k
    np.testing.assert_allclose(
        tr.state[0, 3::3][: len(states) - 1], np.array(states[:-1]), rtol=1e-12, atol=1e-12
    )


def test_controllers_satisfy_the_protocol():
    assert isinstance(PIDController("pid1"), Controller)
    assert isinstance(PolicyController(linear_policy, "err3"), Controller)


@pytest.mark.parametrize("obs_set", sorted(OBS_SETS))
@pytest.mark.parametrize("condition", ["nominal", "motor_failure", "wind"])
@pytest.mark.parametrize("features", ["", "+paper", "+wind+failure", "+gust"])
def test_env_checker_and_observation_sizes(obs_set, condition, features):
    e = gym.make(ENV_ID, obs_set=obs_set + features, condition=condition).unwrapped
    check_env(e, skip_render_check=True)
    paper = {"nominal": 0, "motor_failure": 1, "wind": 7}[condition]
    extra = {"": 0, "+paper": paper, "+wind+failure": 4, "+gust": 4}[features]
    assert e.observation_space.shape == (len(OBS_SETS[obs_set]) + extra,)


def test_observation_contents():
    state = np.zeros((1, 10))
    state[0, 1:4] = (1.0, 2.0, 3.0)
    state[0, 7:10] = (0.1, -0.2, 0.3)
    query = np.array([[0.5, 0.5, 0.5]])
    gust = np.array([[0.0, 0.6, 0.8, 4.0]])
    wind = np.array([[1.5, -3.0, 6.0]])  # level attitude: the body frame is the inertial one
    paper = observation_layout("rates_err_thrust7+paper", "wind")
    obs = build_observation(paper, state, query, np.array([0.9]), gust=gust, wind=wind)
    np.testing.assert_allclose(
        obs[0], [0.1, -0.2, 0.3, 0.4, 0.7, 0.2, 0.9, 0.0, 0.6, 0.8, 4.0, 1.0, 2.0, 3.0], rtol=1e-6
    )
    scaled = observation_layout("err3+wind+gust+failure")
    obs = build_observation(
        scaled, state, query, np.array([0.9]), factor=np.array([0.8]), gust=gust, wind=wind
    )
    # paper model: the drag sees -R^T W only, in units of 3 m/s; the peak in the same unit
    np.testing.assert_allclose(
        obs[0], [0.4, 0.7, 0.2, -0.5, 1.0, -2.0, 0.0, 0.6, 0.8, 4.0 / 3.0, 0.2], rtol=1e-6
    )
    # original model: the ground velocity enters the rotors' airspeed
    obs = build_observation(observation_layout("err3+wind"), state, query, np.zeros(1), wind=wind, ground=1.0)
    np.testing.assert_allclose(obs[0, 3:], [(1.0 - 1.5) / 3, (2.0 + 3.0) / 3, (3.0 - 6.0) / 3], rtol=1e-6)
    low, high = observation_bounds("err3", "nominal")
    big = build_observation(observation_layout("err3"), state * 0 + 100.0, query, np.zeros(1))
    assert np.all(big <= high) and np.all(big >= low)


def test_same_seed_same_episode():
    def run(seed):
        e = gym.make(ENV_ID, obs_set="rates_err6", condition="wind").unwrapped
        obs, _ = e.reset(seed=seed)
        out = [obs]
        for _ in range(34):
            obs, r, te, tr, _ = e.step(np.array([0.3, -0.2, 0.1], dtype=np.float32))
            out.append(np.append(obs, r))
            if te or tr:
                break
        return np.concatenate(out)

    assert np.array_equal(run(5), run(5))
    assert not np.array_equal(run(5), run(6))


def test_reward_truncation_and_termination():
    e = gym.make(ENV_ID).unwrapped
    e.reset(seed=0)
    steps, truncated, rewards = 0, False, []
    while not truncated:
        _, r, terminated, truncated, info = e.step(np.zeros(3, dtype=np.float32))
        rewards.append(r)
        steps += 1
        assert not terminated
    assert steps == 34 and info["t"] == pytest.approx(1.02)
    assert all(-1.0 <= r <= 0.0 for r in rewards)
    e.reset(seed=0)
    e._state[0, 8] = 16.0  # q beyond 5 pi: terminates at once
    _, r, terminated, truncated, info = e.step(np.zeros(3, dtype=np.float32))
    assert terminated and not truncated and info["out_of_bounds"] and r == -1.0


def test_plateau_steps_follow_the_last_step():
    query = np.array([[0.2, 0.0, -0.1], [0.2, 0.0, -0.1], [0.1, 0.0, 0.3], [0.1, 0.0, 0.3]])
    d = plateau_steps(query, np.array([0.0, 0.0, 0.0]))
    np.testing.assert_allclose(d, [[0.2, 0, -0.1], [0.2, 0, -0.1], [-0.1, 0, 0.4], [-0.1, 0, 0.4]])


@pytest.mark.parametrize(("penalty", "measure"), [(0.0, "absolute"), (2.0, "absolute"), (2.0, "relative")])
def test_overshoot_penalty_is_the_shaped_l1_error(penalty, measure):
    """The excess past the target in rad/s (absolute), or times 0.1 rad/s over the step that
    started its plateau, at least 0.01 rad/s (relative)."""
    e = gym.make(ENV_ID, query_mode="multi_axis", overshoot_penalty=penalty, overshoot_measure=measure)
    e = e.unwrapped
    e.reset(seed=5)
    steps = plateau_steps(e._query, e._state[0, 7:10])
    direction = np.sign(steps)
    scale = 0.1 / np.maximum(np.abs(steps), 0.01) if measure == "relative" else np.ones_like(steps)
    past = []
    for k in range(20):  # full commands: the rates go past their targets
        q = e._query[k].copy()
        _, r, terminated, truncated, _ = e.step(np.ones(3, dtype=np.float32))
        rates = e._state[0, 7:10]
        over = (np.maximum(0.0, (rates - q) * direction[k]) * scale[k]).sum()
        past.append(over)
        want = max(-1.0, -(np.abs(q - rates).sum() + penalty * over) / (3 * np.pi))
        assert r == pytest.approx(want, rel=1e-12, abs=1e-12)
        if terminated or truncated:
            break
    assert max(past) > 0  # the case was exercised


def test_reward_is_the_scaled_l1_error():
    e = gym.make(ENV_ID).unwrapped
    e.reset(seed=2)
    q = e._query[0].copy()
    _, r, *_ = e.step(np.zeros(3, dtype=np.float32))
    assert r == pytest.approx(max(-1.0, -np.abs(q - e._state[0, 7:10]).sum() / (3 * np.pi)))


def test_bad_env_arguments_name_the_parameter():
    with pytest.raises(ValueError, match="obs_set: unknown observation set 'err4'"):
        gym.make(ENV_ID, obs_set="err4")
    with pytest.raises(ValueError, match="condition: unknown value 'rain'"):
        gym.make(ENV_ID, condition="rain")
    with pytest.raises(ValueError, match="model preset: unknown value 'x'"):
        gym.make(ENV_ID, model="x")
    with pytest.raises(ValueError, match="query_mode: unknown value 'y'"):
        gym.make(ENV_ID, query_mode="y")
    with pytest.raises(ValueError, match=r"queries: expected shape \[N, 667, 3\]"):
        rollout(PIDController("pid2"), np.zeros((3, 100, 3)))


@pytest.mark.parametrize(
    "layout, test_condition, expected_tail",
    [
        ("motor_failure", "nominal", [1.0]),
        ("motor_failure", "motor_failure", None),
        ("wind", "nominal", [0.0, 0.0, 0.0, 0.0]),
    ],
)
def test_the_paper_layout_follows_its_training_condition(layout, test_condition, expected_tail):
    seen = []

    def recording_policy(obs):
        seen.append(obs.copy())
        return np.zeros((obs.shape[0], 3))

    q = sample_queries(0, 2, horizon=1.0)
    tr = rollout(
        PolicyController(recording_policy, "err3+paper", obs_condition=layout),
        q,
        condition=test_condition,
        horizon=1.0,
        preset="original",
    )
    dim = 3 + {"motor_failure": 1, "wind": 7}[layout]
    assert seen[0].shape == (2, dim)
    if expected_tail is None:  # the sampled factor of the test condition
        np.testing.assert_allclose(seen[0][:, 3], tr.failure_factor)
    else:
        np.testing.assert_allclose(seen[0][0, 3 : 3 + len(expected_tail)], expected_tail)


def _env_episode_errors_and_obs(e, seed: int, action):
    """Roll one episode of the env with a constant action: (errors [T, 3], observations [T, dim])."""
    obs, _ = e.reset(seed=seed)
    errors, seen = [], [obs]
    k = 0
    while True:
        errors.append(e._query[k] - e._state[0, 7:10])
        obs, _, terminated, truncated, _ = e.step(action)
        k += 1
        seen.append(obs)
        if terminated or truncated:
            break
    errors.append(e._query[k] - e._state[0, 7:10])
    return np.array(errors), np.array(seen)


@pytest.mark.parametrize("action", [(0.0, 0.0, 0.0), (1.0, -1.0, 1.0)])
def test_integrated_error_observation_matches_the_plain_reference(action):
    e = gym.make(ENV_ID, obs_set="err_int6").unwrapped
    act = np.array(action, dtype=np.float32)
    for seed in (3, 4):  # the second episode starts from zero again
        errors, seen = _env_episode_errors_and_obs(e, seed, act)
        low, high = e.observation_space.low, e.observation_space.high
        want = np.clip(
            np.concatenate([errors, INTEGRAL_GAIN * integrate_error_reference(errors)], axis=1), low, high
        )
        np.testing.assert_allclose(seen, want, rtol=1e-5, atol=1e-6)
    assert np.all(np.abs(seen[:, 3:]) <= INTEGRAL_GAIN * INTEGRAL_MAX + 1e-6)


def test_integrated_error_is_bounded_and_reset_per_episode():
    errors = np.full((400, 3), 0.7)
    errors[:, 1] *= -1
    ref = integrate_error_reference(errors)
    assert ref[-1, 0] == INTEGRAL_MAX and ref[-1, 1] == -INTEGRAL_MAX
    # the policy adapter integrates the rollout's errors, from zero in every rollout
    seen = []

    def record(obs):
        seen.append(obs.copy())
        return np.zeros((obs.shape[0], 3))

    ctl = PolicyController(record, "err_int6")
    query = sample_queries(0, 2, horizon=2.0)
    tr1 = rollout(ctl, query, horizon=2.0, seed=0)
    first = np.array(seen)
    seen.clear()
    rollout(ctl, query, horizon=2.0, seed=0)
    np.testing.assert_array_equal(np.array(seen), first)  # reset, not carried over
    # against the reference on the rollout's own errors (state before each control step)
    err = tr1.query[:, ::3] - tr1.state[:, ::3, 7:10]
    for n in range(2):
        want = INTEGRAL_GAIN * integrate_error_reference(err[n])
        np.testing.assert_allclose(first[: want.shape[0], n, 3:], want, rtol=1e-5, atol=1e-6)
