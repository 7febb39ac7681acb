"""Plain reference implementations of the smaller kernels, and hypothesis checks that the
compiled ones agree: the observation builder, the gust signals and the observers'
statistics pass."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from quadsweep.env.disturbances import (
    GustSchedule,
    sample_gusts,
    wind_features,
    wind_features_reference,
    wind_velocity,
    wind_velocity_reference,
)
from quadsweep.env.observations import BASE_SETS, build_observation, observation_layout, observation_reference
from quadsweep.stl.observers import _statistics

finite = st.floats(-20, 20, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(
    base=st.sampled_from(sorted(BASE_SETS)),
    tokens=st.lists(st.sampled_from(["wind", "gust", "failure", "paper"]), unique=True),
    condition=st.sampled_from(["nominal", "motor_failure", "wind"]),
    state=arrays(np.float64, (4, 10), elements=finite),
    query=arrays(np.float64, (4, 3), elements=finite),
    thrust=arrays(np.float64, (4,), elements=st.floats(-1, 2)),
    gust=arrays(np.float64, (4, 4), elements=finite),
    wind=arrays(np.float64, (4, 3), elements=finite),
    factor=arrays(np.float64, (4,), elements=st.floats(0.0, 1.0)),
    integral=arrays(np.float64, (4, 3), elements=st.floats(-1, 1)),
    ground=st.sampled_from([0.0, 1.0]),
)
def test_observation_kernel_matches_plain_numpy(
    base, tokens, condition, state, query, thrust, gust, wind, factor, integral, ground
):
    layout = observation_layout("+".join([base, *tokens]), condition)
    want = observation_reference(layout, state, query, thrust, integral, factor, gust, wind, ground)
    got = build_observation(layout, state, query, thrust, integral, factor, gust, wind, ground)
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-6)


def plain_statistics(plateau, step, overshoot, offset, rise, robs, evaluated, alpha, beta):
    """The golden README's definitions, one trace at a time, in plain Python."""
    rows = []
    for k in range(plateau.shape[0]):
        idx = [i for i in range(plateau.shape[1]) if evaluated[i] and plateau[k, i]]
        size = [abs(step[k, i]) for i in idx]
        off = [
            100 * offset[k, i] / s if offset[k, i] > beta * s else 0.0 for i, s in zip(idx, size, strict=True)
        ]
        ovs = [
            100 * overshoot[k, i] / s if overshoot[k, i] > alpha * s else 0.0
            for i, s in zip(idx, size, strict=True)
        ]
        reached = [rise[k, i] for i in idx if math.isfinite(rise[k, i])]
        nan = math.nan
        rows.append(
            [
                len(idx),
                sum(1 for i, s in zip(idx, size, strict=True) if offset[k, i] > beta * s),
                sum(off) / len(idx) if idx else nan,
                max(off) if idx else nan,
                sum(1 for i, s in zip(idx, size, strict=True) if overshoot[k, i] > alpha * s),
                sum(ovs) / len(idx) if idx else nan,
                max(ovs) if idx else nan,
                len(reached),
                len(idx) - len(reached),
                sum(reached) / len(reached) if reached else nan,
                max(reached) if reached else nan,
                *[
                    min([r[k, i] for i in range(plateau.shape[1]) if evaluated[i]], default=math.inf)
                    for r in robs
                ],
            ]
        )
    return np.array(rows, dtype=float)


@settings(max_examples=150, deadline=None)
@given(
    data=st.data(),
    n=st.integers(1, 12),
)
def test_statistics_kernel_matches_plain_python(data, n):
    shape = (3, n)
    plateau = data.draw(arrays(np.bool_, shape))
    step = data.draw(arrays(np.float64, shape, elements=st.floats(0.01, 1) | st.floats(-1, -0.01)))
    overshoot = data.draw(arrays(np.float64, shape, elements=st.floats(-1, 1)))
    offset = data.draw(arrays(np.float64, shape, elements=st.floats(0, 1)))
    rise = data.draw(arrays(np.float64, shape, elements=st.floats(0, 0.5) | st.just(math.inf)))
    robs = [data.draw(arrays(np.float64, shape, elements=st.floats(-5, 5))) for _ in range(3)]
    evaluated = data.draw(arrays(np.bool_, (n,)))
    alpha, beta = data.draw(st.floats(0, 0.5)), data.draw(st.floats(0, 0.5))
    got = np.empty((3, 14))
    _statistics(plateau, step, overshoot, offset, rise, *robs, evaluated, alpha, beta, got)
    want = plain_statistics(plateau, step, overshoot, offset, rise, robs, evaluated, alpha, beta)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12, equal_nan=True)


@settings(max_examples=60, deadline=None)
@given(
    sampler=st.sampled_from(["paper", "original"]),
    seed=st.integers(0, 2**32 - 1),
    horizon=st.floats(0.05, 25.0),
    peak=st.one_of(st.just(0.0), st.floats(1e-3, 20.0)),  # no subnormal speeds: norms underflow
    times=arrays(np.float64, st.integers(1, 300), elements=st.floats(0.0, 30.0)),
)
def test_gust_signals_match_the_numpy_reference(sampler, seed, horizon, peak, times):
    gusts = sample_gusts(np.random.default_rng(seed), sampler, horizon, peak)
    times = np.sort(times)
    np.testing.assert_allclose(wind_velocity(gusts, times), wind_velocity_reference(gusts, times), atol=1e-12)
    np.testing.assert_allclose(wind_features(gusts, times), wind_features_reference(gusts, times), atol=1e-12)


def test_gust_signals_without_gusts_are_zero():
    empty = GustSchedule(np.zeros(0), np.zeros(0), np.zeros(0), np.zeros((0, 3)), "paper")
    times = np.linspace(0, 1, 5)
    assert not wind_velocity(empty, times).any() and not wind_features(empty, times).any()
    assert not wind_features_reference(empty, times).any()
