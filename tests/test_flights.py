"""Training flights (env.crazyflie_attitude): training episodes as consecutive windows of
evaluation-length flights, so that training visits the states evaluation judges."""

from __future__ import annotations

import numpy as np
import pytest

from quadsweep.env.conditions import KINDS
from quadsweep.env.crazyflie_attitude import CrazyflieAttitudeEnv
from quadsweep.env.params import SUBSTEPS
from quadsweep.env.pid import make_controller
from quadsweep.env.queries import n_control_steps
from quadsweep.env.reward import REWARD_SCALE, OvershootMeasure, overshoot_error, overshoot_weights
from quadsweep.env.rollout import Disturbances, rollout, sample_disturbances
from quadsweep.pipeline.evaluate import saturation
from quadsweep.pipeline.spec import EvalSpec
from quadsweep.pipeline.windows import evaluation_shares, fly_training_env, training_shares
from quadsweep.store import schema as S

CONDITIONS = ("nominal", "motor_failure", "wind")


@pytest.mark.parametrize("condition", CONDITIONS)
def test_a_flight_reproduces_the_evaluation_episode_step_for_step(condition):
    """A flight started as evaluation episode i, flown window by window by PID2, is the
    rollout of PID2 on episode i's disturbances and the flight's queries, every state."""
    seed, episode, horizon = 7, 3, 20.0
    env = CrazyflieAttitudeEnv(condition=condition, query_mode="multi_axis", flight_s=horizon)
    pid = make_controller("pid2")
    pid.reset(1)
    k_total = n_control_steps(horizon)
    states, queries, windows = [], [], []
    _, info = env.reset(seed=seed, options={"episode": episode})
    while len(states) < k_total:
        windows.append(info["window"])
        for _ in range(env.episode_steps):
            inp = env.control_input()
            states.append(inp.state[0])
            queries.append(inp.query[0])
            _, _, terminated, truncated, _ = env.step(pid(inp)[0, 1:] / np.array([400.0, 400.0, 1000.0]))
            assert not terminated
            if len(states) == k_total or truncated:
                break
        _, info = env.reset()
    assert windows == list(range(len(windows))) and len(windows) == 20
    dist = sample_disturbances(seed, episode + 1, condition, horizon=horizon)
    one = Disturbances(*(a[episode : episode + 1] for a in dist))
    trace = rollout(
        make_controller("pid2"), np.array(queries)[None], condition, horizon=horizon, disturbances=one
    )
    expected = trace.state[0, ::SUBSTEPS][:k_total]
    np.testing.assert_allclose(np.array(states), expected, rtol=1e-9, atol=1e-9)
    if condition == "wind":  # the flight's gusts are the episode's, carried into every window
        assert np.abs(trace.wind).max() > 0


@pytest.mark.parametrize("measure", list(OvershootMeasure))
def test_a_flights_overshoot_shaping_follows_the_flights_plateaus(measure):
    """Every step's reward in a flight is the recipe's (overshoot_penalty 2) over the whole
    flight: a plateau that began in an earlier window keeps its own step (its sign, and its
    size for the relative measure), never one drawn from the rates at the window's start
    (which sit near its value)."""
    env = CrazyflieAttitudeEnv(
        query_mode="multi_axis", flight_s=20.0, overshoot_penalty=2.0, overshoot_measure=measure
    )
    pid = make_controller("pid2")
    pid.reset(1)
    env.reset(seed=5, options={"episode": 0})
    rates, queries, rewards = [env._state[0, 7:10].copy()], [], []
    for _ in range(20):
        for _ in range(env.episode_steps):
            inp = env.control_input()
            queries.append(inp.query[0])
            _, reward, terminated, truncated, _ = env.step(pid(inp)[0, 1:] / np.array([400.0, 400.0, 1000.0]))
            rewards.append(reward)
            rates.append(env._state[0, 7:10].copy())  # the rates after the step, which it judges
            assert not terminated
            if truncated:
                break
        env.reset()
    q, x = np.array(queries), np.array(rates)
    weight = overshoot_weights(q, x[0], measure)
    errors = [
        np.abs(q[k] - x[k + 1]).sum() + 2.0 * overshoot_error(x[k + 1], q[k], weight[k])
        for k in range(len(q))
    ]
    np.testing.assert_allclose(
        rewards, np.maximum(-1.0, -np.array(errors) / REWARD_SCALE), rtol=1e-9, atol=1e-12
    )
    # what each window alone would say: wrong somewhere, the case this test is about
    alone = [
        overshoot_weights(q[w : w + 34], x[w], measure) != weight[w : w + 34] for w in range(34, 680, 34)
    ]
    assert np.mean(alone) > 0.01


def test_fresh_episodes_never_meet_the_cap_and_flights_do():
    """The defect flights mend, as a measurement that can fail: under motor failure, PID2's
    fresh 1 s training episodes never bring the thrust to its cap; its flights do."""
    pid = make_controller("pid2")
    fresh = fly_training_env(
        CrazyflieAttitudeEnv(condition="motor_failure", query_mode="multi_axis"), pid, 60, 0
    )
    flights = fly_training_env(
        CrazyflieAttitudeEnv(condition="motor_failure", query_mode="multi_axis", flight_s=20.0), pid, 200, 0
    )
    assert training_shares(fresh, "paper", "motor_failure")[S.THRUST_SATURATED] == 0.0
    assert training_shares(flights, "paper", "motor_failure")[S.THRUST_SATURATED] > 10.0


@pytest.mark.parametrize("condition", CONDITIONS)
def test_flights_meet_the_limits_as_often_as_evaluation(condition):
    """Per condition, PID2's share of training steps at the thrust cap, with motor 1 at its
    ceiling and with wind beyond authority is within a factor of 2 of the evaluation's
    (where evaluation meets the limit at all)."""
    env = CrazyflieAttitudeEnv(condition=condition, query_mode="multi_axis", flight_s=20.0)
    train = training_shares(fly_training_env(env, make_controller("pid2"), 600, 1), "paper", condition)
    judged = evaluation_shares(make_controller("pid2"), EvalSpec(queries=30), condition, "paper")
    for key in (S.THRUST_SATURATED, S.MOTOR1_CAPPED, S.BEYOND_AUTHORITY):
        if judged[key] > 1.0:
            assert judged[key] / 2 <= train[key] <= 2 * judged[key], (key, train[key], judged[key])
        else:
            assert train[key] <= 2.0, (key, train[key], judged[key])
    assert KINDS[condition].aero == (judged[S.BEYOND_AUTHORITY] > 0)


def test_the_training_shares_are_the_evaluations_on_the_same_samples():
    """training_shares and saturation count the same way: one trace's control steps, read
    as training samples, give the trace's shares at those steps."""
    spec = EvalSpec(queries=4)
    from quadsweep.pipeline.evaluate import regenerate_trace
    from quadsweep.pipeline.windows import TrainingSamples

    trace = regenerate_trace(make_controller("pid2"), spec, "wind", "paper")
    steps = slice(0, None, SUBSTEPS)
    samples = TrainingSamples(
        trace.state[:, steps],
        trace.commands[:, steps],
        trace.wind[:, steps],
        trace.failure_factor,
        ["wind"] * 4,
    )
    sub = trace._replace(
        commands=trace.commands[:, steps], state=trace.state[:, steps], wind=trace.wind[:, steps]
    )
    assert training_shares(samples, "paper", "wind") == pytest.approx(saturation(sub, "paper", True))


def test_a_mixture_draws_its_condition_per_flight():
    from quadsweep.env.conditions import parse_mixture

    env = CrazyflieAttitudeEnv(
        condition=parse_mixture({"nominal": 0.5, "wind": 0.5}, "m"), query_mode="multi_axis", flight_s=5.0
    )
    _, first = env.reset(seed=2)
    seen = [(first["window"], first["condition"])]
    for _ in range(40):
        done = False
        while not done:
            _, _, term, trunc, _ = env.step(np.zeros(3))
            done = term or trunc
        _, info = env.reset()
        seen.append((info["window"], info["condition"]))
    flights = [[]]
    for window, cond in seen:
        if window == 0 and flights[-1]:
            flights.append([])
        flights[-1].append(cond)
    assert all(len(set(f)) == 1 for f in flights)  # one condition per flight
    assert {f[0] for f in flights} == {"nominal", "wind"}
    assert {len(f) for f in flights[:-1]} == {5}  # 5 s: five 1 s windows


@pytest.mark.parametrize("value", [0.5, -1, "long"])
def test_a_flight_shorter_than_an_episode_is_refused_in_one_line(value):
    from quadsweep.errors import InputError
    from quadsweep.pipeline.spec import TrialSpec

    with pytest.raises(InputError, match="^train_flight_s: "):
        TrialSpec(algo="td3", train_flight_s=value)
    with pytest.raises(ValueError, match="^flight_s: "):
        CrazyflieAttitudeEnv(flight_s=0.5)
