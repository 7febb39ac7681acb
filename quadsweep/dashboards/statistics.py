"""Seed statistics through rliable (Agarwal et al., "Deep RL at the Edge of the Statistical
Precipice", NeurIPS 2021), the field's reference: the interquartile mean with stratified-
bootstrap confidence intervals, performance profiles and the probability of improvement.

Each statistic here is rliable's own, called on a score matrix of shape [runs, tasks] with
one task (one OK column under one test condition); the bootstrap draws come from a seeded
``RandomState``, so a report is reproducible (:func:`iqm_ci` says why it draws them itself).

| statistic | rliable | on |
|---|---|---|
| IQM and its CI | ``library.get_interval_estimates`` of ``metrics.aggregate_iqm`` | a recipe's seeds |
| probability of improvement | ``metrics.probability_of_improvement`` | two recipes' seeds |
| performance profile | ``library.create_performance_profile`` | every (seed, checkpoint) of an algorithm |
"""

from __future__ import annotations

import math
import warnings
from typing import NamedTuple

import numpy as np

from quadsweep.errors import InputError, expect_int


class Bootstrap(NamedTuple):
    """How confidence intervals are drawn: level in (0, 1), resamples, seed."""

    level: float = 0.95
    reps: int = 2000
    seed: int = 0


def check_bootstrap(level: float, reps: int, seed: int = 0) -> Bootstrap:
    if isinstance(level, bool) or not isinstance(level, int | float) or not 0 < level < 1:
        raise InputError(f"--ci: {level!r} is not a confidence level; expected a number in (0, 1), e.g. 0.95")
    expect_int(reps, "--bootstrap", 1, "a positive number of resamples, e.g. 2000")
    return Bootstrap(float(level), reps, int(seed))


DEFAULT_BOOTSTRAP = Bootstrap()


def iqm_ci(values: list[float], boot: Bootstrap = DEFAULT_BOOTSTRAP) -> tuple[float, float, float]:
    """(IQM, CI low, CI high) of one column's values over seeds; NaN if any is missing.

    rliable's stratified bootstrap with one task, drawn from ``RandomState(boot.seed)``, at
    once for all resamples. rliable draws its resamples from numpy's global generator (its
    ``update_indices`` calls ``np.random.choice``, whatever ``random_state`` it is given), so
    its interval moved with whatever had drawn before it; here the same seed gives the same
    interval. The draws are the ones rliable makes after ``np.random.seed(boot.seed)``, and the
    statistic and percentiles are its own: :func:`iqm_ci_reference` is the plain call, and a
    test holds the two equal."""
    scores = np.asarray(values, dtype=np.float64)
    if scores.size == 0 or not np.all(np.isfinite(scores)):
        return math.nan, math.nan, math.nan
    n = scores.size
    samples = scores[np.random.RandomState(boot.seed).choice(n, size=(boot.reps, n))]
    estimates = interquartile_mean(samples, axis=1)
    alpha = (1.0 - boot.level) / 2
    low, high = np.percentile(estimates, [100 * alpha, 100 * (1.0 - alpha)])
    return float(interquartile_mean(scores)), float(low), float(high)


def interquartile_mean(a: np.ndarray, axis: int = 0) -> np.ndarray:
    """The mean of the middle half along ``axis``: scipy's ``trim_mean(a, 0.25, axis)`` (which
    rliable's IQM calls) step for step, the same partition and the same mean, so the same
    bits; without importing ``scipy.stats``, which costs a report a second of start-up."""
    nobs = a.shape[axis]
    low = int(0.25 * nobs)
    high = nobs - low
    kept = np.partition(a, (low, high - 1), axis)
    window = [slice(None)] * kept.ndim
    window[axis] = slice(low, high)
    return np.mean(kept[tuple(window)], axis=axis)


def iqm_cis(columns: dict[str, list[float]], boot: Bootstrap = DEFAULT_BOOTSTRAP) -> dict[str, tuple]:
    """:func:`iqm_ci` of each column."""
    return {name: iqm_ci(values, boot) for name, values in columns.items()}


def iqm_ci_reference(values: list[float], boot: Bootstrap = DEFAULT_BOOTSTRAP) -> tuple[float, float, float]:
    """rliable's own call, one resample at a time, after seeding numpy's global generator
    (the reference :func:`iqm_ci` is tested against)."""
    from rliable import library, metrics

    scores = np.asarray(values, dtype=np.float64)
    if scores.size == 0 or not np.all(np.isfinite(scores)):
        return math.nan, math.nan, math.nan
    np.random.seed(boot.seed)
    with warnings.catch_warnings():  # arch deprecates the RandomState that rliable hands it
        warnings.filterwarnings("ignore", category=FutureWarning, module="arch")
        point, interval = library.get_interval_estimates(
            {"x": scores[:, None]},
            lambda s: np.array([metrics.aggregate_iqm(s)]),
            reps=boot.reps,
            confidence_interval_size=boot.level,
            random_state=np.random.RandomState(boot.seed),
        )
    return float(point["x"][0]), float(interval["x"][0, 0]), float(interval["x"][1, 0])


def probability_of_improvement(x: list[float], y: list[float]) -> float:
    """P(X > Y): that a run of recipe X scores above a run of recipe Y (ties count half)."""
    from rliable import metrics

    a, b = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if a.size == 0 or b.size == 0 or not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        return math.nan
    return float(metrics.probability_of_improvement(a[:, None], b[:, None]))


def performance_profiles(scores: dict[str, list[float]], taus: np.ndarray) -> dict[str, np.ndarray]:
    """For each name, the fraction of its runs scoring above each tau."""
    from rliable import library

    matrices = {k: np.asarray(v, dtype=np.float64)[:, None] for k, v in scores.items() if v}
    profiles, _ = library.create_performance_profile(matrices, taus)
    return {k: np.asarray(v) for k, v in profiles.items()}
