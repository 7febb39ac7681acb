"""Query generator: class bounds, max step, the 45 degree integral, quantisation, seeds."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadsweep.env.queries import (
    CONTROL_DT,
    QUERY_CLASSES,
    n_control_steps,
    on_control_grid,
    sample_axis_breakpoints,
    sample_queries,
    sample_training_query,
)


def test_episode_lengths_match_the_original():
    assert n_control_steps(1.0) == 34
    assert n_control_steps(20.0) == 667


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), name=st.sampled_from(sorted(QUERY_CLASSES)))
def test_breakpoints_respect_class_bounds_step_and_integral(seed, name):
    cls = QUERY_CLASSES[name]
    bp = sample_axis_breakpoints(np.random.default_rng(seed), cls, 20.0)
    lo, hi = cls.amplitude
    assert bp.times[0] == 0 and np.all(np.diff(bp.times) > 0) and bp.times[-1] < 20.0
    assert np.all((bp.values >= lo) & (bp.values <= hi))
    durations = np.diff(bp.times)
    assert np.all((durations >= cls.duration[0]) & (durations <= cls.duration[1]))
    assert np.all(np.abs(np.diff(bp.values)) <= cls.max_step)
    # I accumulates (length of the previous plateau) x (new amplitude): the original's filter.
    running = np.cumsum(durations * bp.values[1:])
    assert np.all(np.abs(running) <= math.pi / 4)


def test_changes_move_up_to_the_next_control_grid_point():
    bp = sample_axis_breakpoints(np.random.default_rng(3), QUERY_CLASSES["easy"], 20.0)
    grid = on_control_grid(bp, 20.0)
    changes = np.flatnonzero(np.diff(grid)) + 1
    expected = np.ceil(bp.times[1:] / CONTROL_DT - 1e-9).astype(int)
    expected = expected[expected <= 665]
    assert np.array_equal(changes, expected)
    assert grid[-1] == grid[665]  # the value at 19.95 s holds to the end


def test_same_seed_same_queries_and_different_seed_different_queries():
    a = sample_queries(42, 100)
    assert a.shape == (100, 667, 3)
    assert np.array_equal(a, sample_queries(42, 100))
    assert not np.array_equal(a, sample_queries(43, 100))
    # Independent axes: no two axes of an episode share a query.
    assert not np.array_equal(a[0, :, 0], a[0, :, 1])


def test_queries_are_pinned_for_seed_zero():
    # Guards cross-machine reproducibility: PCG64 streams are platform independent.
    # Recorded once on x86_64; any machine must draw the same 100 queries for seed 0.
    q = sample_queries(0, 100)
    assert q[0, 0, 0] == pytest.approx(0.054784674928581745, abs=1e-15)
    assert q[7, 300, 2] == pytest.approx(-0.011933997894673476, abs=1e-15)
    assert q.sum() == pytest.approx(-250.03011773899493, abs=1e-9)


@pytest.mark.parametrize("mode", ["original", "paper", "multi_axis"])
def test_training_queries(mode):
    rng = np.random.default_rng(0)
    qs = [sample_training_query(rng, mode) for _ in range(200)]
    assert all(q.shape == (34, 3) for q in qs)
    active = np.array([(np.abs(q) > 0).any(axis=0).sum() for q in qs])
    if mode == "multi_axis":
        assert (active == 3).mean() > 0.95
        assert max(np.abs(q).max() for q in qs) <= 0.2
    else:
        assert np.all(active <= 1)
        assert max(np.abs(q).max() for q in qs) > 0.5
    if mode == "paper":  # a plateau, then 0
        assert any(q[0].any() and not q[-1].any() for q in qs)
    if mode == "original":  # constant over the episode
        assert all(np.all(q == q[0]) for q in qs)


def test_unknown_class_and_mode_are_rejected():
    with pytest.raises(ValueError, match="query_class: unknown value 'extreme'; expected one of"):
        sample_queries(0, 3, "extreme")
    with pytest.raises(ValueError, match="query_mode: unknown value 'x'"):
        sample_training_query(np.random.default_rng(0), "x")
    with pytest.raises(ValueError, match="positive number of queries"):
        sample_queries(0, 0)
