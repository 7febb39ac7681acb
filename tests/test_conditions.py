"""Conditions and severities: calibration of `paper`, severity 0 and monotonicity, one model
of an episode for the env and the batch rollout, trial identity, and bad input."""

from __future__ import annotations

import numpy as np
import pytest

import quadsweep.pipeline.spec as spec_module
from quadsweep.env.conditions import Condition, check_severity, parse_conditions
from quadsweep.env.crazyflie_attitude import CrazyflieAttitudeEnv
from quadsweep.env.params import get_preset
from quadsweep.env.pid import PIDController
from quadsweep.env.queries import sample_queries
from quadsweep.env.rollout import rollout, sample_disturbances
from quadsweep.pipeline.evaluate import evaluate_pid
from quadsweep.pipeline.spec import EvalSpec, TrialSpec
from quadsweep.sweep.grid import GridError, load_grid, parse_grid

OK = ("ok_rise", "ok_offset", "ok_overshoot")
SEED = 3  # the calibration was chosen on seeds 7 and 11; the tests check it elsewhere


def ok_sum(row: dict) -> float:
    return sum(row[k] for k in OK)


@pytest.fixture(scope="module")
def pid2_nominal():
    return evaluate_pid("pid2", 100, "nominal", "paper", "easy", SEED, "published")


@pytest.mark.parametrize("condition", ["motor_failure", "wind"])
def test_paper_default_severity_is_a_graded_loss(pid2_nominal, condition):
    row = evaluate_pid("pid2", 100, condition, "paper", "easy", SEED, "published")
    assert ok_sum(row) <= ok_sum(pid2_nominal) - 5  # not a no-op
    assert row["ok_rise"] >= 20  # not a collapse
    assert row["avg_offset"] < 100


def test_wind_severity_zero_is_drag_on_in_still_air():
    q = sample_queries(SEED, 4, horizon=2.0)
    zero = rollout(PIDController("pid2"), q, "wind", "paper", seed=SEED, horizon=2.0, severity=0.0)
    # By hand: the nominal episodes (same initial states), drag switched on, no wind at all.
    still = sample_disturbances(SEED, 4, "nominal", "paper", horizon=2.0)
    by_hand = rollout(PIDController("pid2"), q, "wind", "paper", horizon=2.0, disturbances=still)
    nominal = rollout(PIDController("pid2"), q, "nominal", "paper", horizon=2.0, disturbances=still)
    assert not zero.wind.any()
    np.testing.assert_array_equal(zero.state, by_hand.state)
    assert not np.array_equal(zero.state, nominal.state)  # drag does act


def test_paper_still_air_does_not_tumble():
    row = evaluate_pid("pid2", 100, "wind", "paper", "easy", SEED, "published", severity=0.0)
    assert row["diverged"] == 0 and row["ok_rise"] > 60


@pytest.mark.parametrize("condition", ["motor_failure", "wind"])
def test_severity_is_monotone_for_pid2(condition):
    grid = load_grid("grids/robustness.yaml")
    sevs = sorted(c.severity for c in grid.trials[0].eval.test_conditions if c.name == condition)
    assert sevs[0] == 0.0 and len(sevs) >= 3
    first, last = (
        evaluate_pid("pid2", 100, condition, "paper", "easy", SEED, "published", severity=s)
        for s in (sevs[0], sevs[-1])
    )
    assert ok_sum(last) <= ok_sum(first)


@pytest.mark.parametrize("condition", ["motor_failure", "wind"])
@pytest.mark.parametrize("model", ["paper", "original"])
def test_env_and_batch_rollout_see_the_same_episode(condition, model):
    batch = sample_disturbances(5, 4, condition, model, horizon=20.0)
    env = CrazyflieAttitudeEnv(condition=condition, model=model, episode_s=1.0)
    for i in (0, 3):
        _, info = env.reset(seed=5, options={"episode": i})
        np.testing.assert_array_equal(env._state[0], batch.initial_state[i])
        assert info["failure_factor"] == batch.failure_factor[i]
        n_sim = env._wind.shape[1]  # the 1 s episode's wind is the start of the 20 s one
        np.testing.assert_array_equal(env._wind[0], batch.wind[i, :n_sim])
        if condition == "wind":
            np.testing.assert_array_equal(env._gust[:30], batch.wind_features[i, :30])
    assert np.abs(batch.wind).max() > 0 if condition == "wind" else batch.failure_factor.min() == 0.8


def test_episode_i_does_not_depend_on_the_batch_size():
    small = sample_disturbances(2, 3, "wind", "paper")
    large = sample_disturbances(2, 10, "wind", "paper")
    np.testing.assert_array_equal(small.wind, large.wind[:3])
    np.testing.assert_array_equal(small.initial_state, large.initial_state[:3])


def test_trial_identity_changes_with_the_model_version(monkeypatch):
    spec = TrialSpec(algo="td3", total_steps=100, checkpoints=1)
    before = spec.trial_id
    monkeypatch.setattr(spec_module, "MODEL_VERSION", spec_module.MODEL_VERSION + 1)
    assert spec.trial_id != before


def test_severity_is_part_of_the_trial_identity_and_of_its_evaluations():
    a = TrialSpec(algo="td3", train_condition="wind", train_severity=2.0, total_steps=100, checkpoints=1)
    b = TrialSpec(algo="td3", train_condition="wind", train_severity=4.0, total_steps=100, checkpoints=1)
    assert a.trial_id != b.trial_id
    ev = EvalSpec(test_conditions=["nominal", {"wind": [0, 1.5]}, "motor_failure@0.1"])
    assert ev.test_conditions == (
        Condition("nominal"),
        Condition("wind", 0.0),
        Condition("wind", 1.5),
        Condition("motor_failure", 0.1),
    )
    again = TrialSpec.from_dict(TrialSpec(algo="pid2", eval=ev).to_dict())
    assert again.eval == ev  # the stored form round-trips
    assert [c.label(get_preset("paper")) for c in ev.test_conditions] == [
        "nominal",
        "wind@0",
        "wind@1.5",
        "motor_failure@0.1",
    ]


@pytest.mark.parametrize(
    "entry, message",
    [
        ({"wind": -1.0}, r"eval.test_conditions\[0\].wind: -1.0 is outside \[0, 20\] for wind"),
        ({"nominal": 0.5}, r"eval.test_conditions\[0\].nominal: nominal takes no severity"),
        ({"motor_failure": 1.0}, r"motor_failure: 1.0 is outside \[0, 1\) for motor_failure"),
        ("wind@fast", r"eval.test_conditions\[0\]: severity 'fast' of 'wind@fast' is not a number"),
        ({"gale": 3}, r"eval.test_conditions\[0\]: unknown condition 'gale'"),
    ],
)
def test_bad_test_severities_name_the_field(entry, message):
    with pytest.raises(ValueError, match=message):
        EvalSpec(test_conditions=[entry])


def test_bad_training_severity_names_the_grid_path():
    base = {"name": "g", "total_steps": 100, "checkpoints": 1}
    with pytest.raises(GridError, match=r"axes.train_condition\[1\].wind\[1\]: -2 is outside"):
        parse_grid({**base, "axes": {"algo": ["td3"], "train_condition": ["nominal", {"wind": [1, -2]}]}})
    with pytest.raises(ValueError, match="train_severity: nominal takes no severity"):
        TrialSpec(algo="td3", train_severity=0.1)
    with pytest.raises(ValueError, match="severity: expected a number for wind, got 'x'"):
        check_severity("wind", "x")


def test_robustness_grid_parses_and_expands():
    grid = load_grid("grids/robustness.yaml")
    conditions = grid.trials[0].eval.test_conditions
    assert {c.name for c in conditions} == {"nominal", "motor_failure", "wind"}
    assert len(conditions) >= 7 and [b.algo for b in grid.baselines] == ["pid1", "pid2"]
    assert parse_conditions({"wind": [1, 2]}, "x") == [Condition("wind", 1.0), Condition("wind", 2.0)]
