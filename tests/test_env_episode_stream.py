"""The training env's episode stream: every reset draws a fresh initial state, query and
disturbance from the env's generator, the same seed gives the same stream, and no two
consecutive episodes are the same; through SB3's own vectorised env too (what training sees)."""

from __future__ import annotations

import numpy as np
import pytest

from quadsweep.env.crazyflie_attitude import CrazyflieAttitudeEnv
from quadsweep.pipeline.model import build_model
from quadsweep.pipeline.spec import TrialSpec
from quadsweep.pipeline.train import make_env

EPISODES = 12


def stream(e: CrazyflieAttitudeEnv, seed: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(initial state, query, wind) of EPISODES episodes: one seeded reset, then plain ones."""
    out = []
    for i in range(EPISODES):
        e.reset(seed=seed if i == 0 else None)
        out.append((e._state[0].copy(), e._query.copy(), e._wind[0].copy()))
    return out


@pytest.mark.parametrize("condition", ["nominal", "motor_failure", "wind"])
def test_each_training_episode_draws_a_fresh_state_and_query(condition):
    episodes = stream(CrazyflieAttitudeEnv(condition=condition, query_mode="multi_axis"), seed=3)
    for (s0, q0, _), (s1, q1, _) in zip(episodes, episodes[1:], strict=False):
        assert not np.array_equal(s0, s1)
        assert not np.array_equal(q0, q1)
    # every episode differs from every other, not only from its predecessor
    keys = {(s.tobytes(), q.tobytes()) for s, q, _ in episodes}
    assert len(keys) == EPISODES


@pytest.mark.parametrize("condition", ["nominal", "wind"])
def test_the_same_seed_gives_the_same_stream(condition):
    def make():
        return CrazyflieAttitudeEnv(condition=condition, query_mode="multi_axis")

    a, b, c = stream(make(), 5), stream(make(), 5), stream(make(), 6)
    for x, y in zip(a, b, strict=True):
        for u, v in zip(x, y, strict=True):
            np.testing.assert_array_equal(u, v)
    assert not np.array_equal(a[0][0], c[0][0])


def test_sb3s_vectorised_env_resets_to_fresh_episodes_from_the_trial_seed():
    """The stream as SB3 drives it: the model seeds its env once, then DummyVecEnv resets it
    after every episode end. The first observation of each episode (err3: the query's first
    value, rates start at 0) differs from the last one's, and the same seed repeats them."""

    def first_observations(seed: int) -> list[np.ndarray]:
        spec = TrialSpec(algo="td3", layers=(8,), query_mode="multi_axis", seed=seed, total_steps=100)
        model = build_model(spec, make_env(spec))
        vec = model.get_env()
        firsts = [vec.reset()[0].copy()]
        while len(firsts) < 6:
            obs, _, done, _ = vec.step(np.zeros((1, 3), dtype=np.float32))
            if done[0]:
                firsts.append(obs[0].copy())
        return firsts

    a = first_observations(0)
    for x, y in zip(a, a[1:], strict=False):
        assert not np.array_equal(x, y)
    for x, y in zip(a, first_observations(0), strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a[1], first_observations(1)[1])
