"""The fast SBX policies (``quadsweep.pipeline.sbx_rollout``) against SBX's own: the same training run
to the bit, for every algorithm, seed and schedule; and a checkpoint that loads back into
the fast policy."""

from __future__ import annotations

import jax
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_pipelines import TINY, tiny_spec

from quadsweep.pipeline.checkpoint import algo_of_zip
from quadsweep.pipeline.classes import algo_classes
from quadsweep.pipeline.model import build_model
from quadsweep.pipeline.train import make_env

pytest.importorskip("sbx")


def trained(spec, fast: bool):
    model = build_model(spec, make_env(spec), fast=fast)
    model.learn(spec.total_steps)
    return model


def parameters(model) -> dict[str, np.ndarray]:
    policy = model.policy
    states = {"actor": policy.actor_state}
    for name in ("qf_state", "vf_state"):
        if hasattr(policy, name):
            states[name] = getattr(policy, name)
    # CrossQ's running statistics too: they are what its actor acts with
    trees = {
        f"{name}/{part}": getattr(state, part)
        for name, state in states.items()
        for part in ("params", "batch_stats")
        if hasattr(state, part)
    }
    return {
        f"{name}/{jax.tree_util.keystr(path)}": np.asarray(leaf)
        for name, tree in trees.items()
        for path, leaf in jax.tree_util.tree_leaves_with_path(tree)
    }


def fast_and_reference_train_alike(algo: str, seed: int, schedule: str) -> None:
    """Both policies of one spec trained: the same parameters and actions, to the bit."""
    hyper = {**TINY[algo], "learning_rate": 1e-3}
    spec = tiny_spec(algo, backend="sbx", seed=seed, hyperparams=hyper, lr_schedule=schedule)
    fast, reference = trained(spec, fast=True), trained(spec, fast=False)
    assert type(fast.policy).__name__.startswith("Fast")
    assert not type(reference.policy).__name__.startswith("Fast")
    ours, theirs = parameters(fast), parameters(reference)
    assert ours.keys() == theirs.keys() and len(ours) > 0
    for name, value in theirs.items():
        np.testing.assert_array_equal(ours[name], value, err_msg=name)
    observations = np.stack([make_env(spec).observation_space.sample() for _ in range(8)])
    for deterministic in (True, False):
        if not deterministic:  # the same key draws the same sample
            fast.policy.key = reference.policy.key = jax.random.PRNGKey(seed)
        np.testing.assert_array_equal(
            fast.predict(observations, deterministic=deterministic)[0],
            reference.predict(observations, deterministic=deterministic)[0],
        )


DRAWS = {
    "algo": st.sampled_from(["ppo", "sac", "td3", "ddpg", "crossq", "tqc", "droq"]),
    "seed": st.integers(0, 2**16),
    "schedule": st.sampled_from(["constant", "linear"]),
}


@settings(max_examples=3, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(**DRAWS)
def test_the_fast_policy_trains_as_sbx_does_to_the_bit(algo, seed, schedule):
    fast_and_reference_train_alike(algo, seed, schedule)


@pytest.mark.slow  # five more draws: `make test-all` and CI
@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(**DRAWS)
def test_the_fast_policy_trains_as_sbx_does_to_the_bit_on_more_draws(algo, seed, schedule):
    fast_and_reference_train_alike(algo, seed, schedule)


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3", "crossq", "tqc", "droq"])
def test_a_fast_checkpoint_loads_back_into_the_fast_policy(tmp_path, algo):
    spec = tiny_spec(algo, backend="sbx")
    model = trained(spec, fast=True)
    model.save(tmp_path / "model.zip")
    assert algo_of_zip(tmp_path / "model.zip") == ("sbx", algo)  # what `sweep evaluate` reads
    loaded = algo_classes("sbx")[algo].load(tmp_path / "model.zip", device="cpu")
    assert type(loaded.policy) is type(model.policy)
    observations = np.stack([make_env(spec).observation_space.sample() for _ in range(4)])
    np.testing.assert_array_equal(
        loaded.predict(observations, deterministic=True)[0],
        model.predict(observations, deterministic=True)[0],
    )
