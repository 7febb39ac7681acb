"""The attitude observers (``specs/attitude.stl``) as a batch API, and their statistics.

:func:`observe` takes batches of (time, rate, query) for the three axes and returns one row
per (episode, axis) with the statistics of the original platform (see
``shared/golden/trajectory_cp_6/README.md``) and the minimum robustness of each property;
:func:`table_columns` aggregates rows into the paper's nine table columns.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
from numba import njit

from quadsweep.stl.errors import InputError
from quadsweep.stl.fast import CompiledSpec
from quadsweep.stl.parser import load_spec
from quadsweep.stl.signals import TIME_TOL, TraceBatch

SPEC_PATH = Path(__file__).with_name("specs") / "attitude.stl"
AXES = ("p", "q", "r")
PRESETS: dict[str, dict[str, float]] = {
    "published": {"eps": 0.01, "T1": 0.25, "T": 0.5, "d": 0.05, "alpha": 0.10, "beta": 0.10, "gamma": 0.05},
    "paper-text": {"eps": 0.01, "T1": 0.25, "T": 0.5, "d": 0.005, "alpha": 0.10, "beta": 0.05, "gamma": 0.05},
}
# Statistics per (episode, axis), named as in the golden expected.json.
N_STABLE_PLATEAUS = "n_stable_plateaus"  # per (episode, axis) row
OFFSET_VIOLATIONS = "offset_violations"
OFFSET_AVG = "offset_rel_pct_avg"
OFFSET_MAX = "offset_rel_pct_max"
OVERSHOOT_VIOLATIONS = "overshoot_violations"
OVERSHOOT_AVG = "overshoot_rel_pct_avg"
OVERSHOOT_MAX = "overshoot_rel_pct_max"
RISING_REACHED = "rising_reached"
RISING_NOT_REACHED = "rising_not_reached"
RISE_AVG = "rising_time_avg_s"
RISE_MAX = "rising_time_max_s"
STAT_NAMES = (
    N_STABLE_PLATEAUS,
    OFFSET_VIOLATIONS,
    OFFSET_AVG,
    OFFSET_MAX,
    OVERSHOOT_VIOLATIONS,
    OVERSHOOT_AVG,
    OVERSHOOT_MAX,
    RISING_REACHED,
    RISING_NOT_REACHED,
    RISE_AVG,
    RISE_MAX,
)
ROBUSTNESS_NAMES = ("overshoot_ok_min_rob", "offset_ok_min_rob", "rising_ok_min_rob")
# The paper's table columns.
TABLE_COLUMNS = (
    "ok_rise",
    "ok_offset",
    "ok_overshoot",
    "avg_rise",
    "avg_offset",
    "avg_overshoot",
    "max_rise",
    "max_offset",
    "max_overshoot",
)
# Clause margins per (episode, axis), the falsification's objective (:func:`plateau_margins`).
CLAUSES = ("overshoot", "offset", "rising")
_TERMS = ("becomes_stable", "step", "overshoot", "offset", "rise_time")
_MARGIN_EXPORTS = ("becomes_stable", "step", "overshoot", "offset", "reach")
_PROPERTIES = ("overshoot_ok", "offset_ok", "rising_ok")


def observer_params(preset: str = "published", overrides: dict[str, float] | None = None) -> dict:
    """Parameter values of a preset, with overrides (each must be a known parameter)."""
    if preset not in PRESETS:
        raise InputError(f"stl preset: unknown value {preset!r}; expected one of {', '.join(PRESETS)}")
    params = dict(PRESETS[preset])
    for key, value in (overrides or {}).items():
        if key not in params:
            raise InputError(f"param {key!r}: unknown; expected one of {', '.join(params)}")
        params[key] = float(value)
    return params


@functools.lru_cache(maxsize=16)
def _compiled(items: tuple[tuple[str, float], ...]) -> CompiledSpec:
    spec = load_spec(SPEC_PATH, dict(items))
    exports = {k: spec.exports[k] for k in (*_TERMS, *_PROPERTIES)}
    return CompiledSpec(exports, robust=_PROPERTIES)


@functools.lru_cache(maxsize=16)
def _compiled_margins(items: tuple[tuple[str, float], ...]) -> CompiledSpec:
    spec = load_spec(SPEC_PATH, dict(items))
    return CompiledSpec({k: spec.exports[k] for k in _MARGIN_EXPORTS}, robust=("reach",))


def _axis_traces(rates: np.ndarray, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """[n_episodes * 3, n] traces (row = episode * 3 + axis) of rates and queries [n_ep, n, 3]."""
    rates, queries = np.asarray(rates, dtype=np.float64), np.asarray(queries, dtype=np.float64)
    if rates.ndim != 3 or rates.shape[2] != 3 or rates.shape != queries.shape:
        raise InputError(
            f"rates and queries: expected equal shapes [n_episodes, n_samples, 3], "
            f"got {rates.shape} and {queries.shape}"
        )
    n_ep, n, _ = rates.shape
    return rates.transpose(0, 2, 1).reshape(n_ep * 3, n), queries.transpose(0, 2, 1).reshape(n_ep * 3, n)


def _evaluated(t: np.ndarray, values: dict[str, float]) -> np.ndarray:
    """The samples a property is judged at: enough look-back (eps) and look-ahead (T)."""
    return (t - t[0] > values["eps"] + TIME_TOL) & (t[-1] - t > values["T"] + TIME_TOL)


def _clause_samples(
    terms: dict[str, np.ndarray], evaluated: np.ndarray, values: dict, min_step: float = 0.0
) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(the plateau starts judged, [traces, n]; each clause's margin at every sample, in
    :data:`CLAUSES` order) from the spec's ``becomes_stable``, ``step``, ``overshoot``,
    ``offset`` and robust ``reach``."""
    size = np.abs(terms["step"])
    starts = np.asarray(terms["becomes_stable"], dtype=bool) & evaluated & (size >= min_step)
    return starts, (
        values["alpha"] * size - terms["overshoot"],
        values["beta"] * size - terms["offset"],
        terms["reach"],
    )


def margins_from_terms(
    terms: dict[str, np.ndarray], evaluated: np.ndarray, values: dict, min_step: float = 0.0
) -> np.ndarray:
    """[traces, 3 clauses]: the smallest margin (rad/s) of each clause over a trace's plateau
    starts with a step of at least ``min_step`` (+inf without one)."""
    starts, per_sample = _clause_samples(terms, evaluated, values, min_step)
    return np.stack([np.where(starts, m, np.inf).min(axis=1) for m in per_sample], axis=1)


def plateau_margins(
    t: np.ndarray,
    rates: np.ndarray,
    queries: np.ndarray,
    preset: str = "published",
    params: dict[str, float] | None = None,
    min_step: float = 0.0,
) -> np.ndarray:
    """How far each clause of the spec is from failing, [n_episodes, 3 axes, 3 clauses]
    (:data:`CLAUSES`), rad/s: the minimum over the plateau starts (where ``becomes_stable``
    holds) of the robustness of the clause's bound (+inf on an axis without a plateau).

    | clause | margin at a plateau start; x rate, q query, s step |
    |---|---|
    | overshoot | ``alpha abs(s) - overshoot`` (``On[0,T1] Max`` of how far x went past q) |
    | offset | ``beta abs(s) - On[T1,T] Max abs(x - q)`` |
    | rising | ``rho(F[0,T] abs(x - q) < gamma abs(q))`` |

    A margin is negative exactly where the observers count a violation (a rising margin of
    exactly 0 aside). Why not the implication's own robustness: ``becomes_stable -> ...``
    is ``max(-rho(becomes_stable), ...)``, and ``rho(becomes_stable)`` is at most ``d`` (0.05
    rad/s), so every violation would read as about -0.05 whatever its size: a flat floor
    that no search can descend. Why not in units of the step: ``becomes_stable`` admits
    steps of under 1e-3 rad/s (a step just before a change of under ``d`` within ``T``), on
    which a relative margin is unbounded below for every controller. ``min_step`` leaves out
    the plateaus whose step is smaller (such a step is judged against the next change)."""
    x, q = _axis_traces(rates, queries)
    values = observer_params(preset, params)
    batch = TraceBatch(t, {"x": x, "q": q}, {"x": -math.inf, "q": -math.inf})
    terms = _compiled_margins(tuple(sorted(values.items()))).evaluate(batch)
    margins = margins_from_terms(terms, _evaluated(batch.t, values), values, min_step)
    return margins.reshape(-1, 3, 3)


def worst_plateau_start(
    t: np.ndarray, rate: np.ndarray, query: np.ndarray, clause: int, preset: str = "published"
) -> float:
    """The time of the plateau start where one axis's ``clause`` margin is lowest (``rate``
    and ``query`` [n]); NaN without a plateau. For a figure to point at the worst case."""
    values = observer_params(preset)
    batch = TraceBatch(t, {"x": rate[None], "q": query[None]}, {"x": -math.inf, "q": -math.inf})
    terms = _compiled_margins(tuple(sorted(values.items()))).evaluate(batch)
    starts, per_sample = _clause_samples(terms, _evaluated(batch.t, values), values)
    if not starts.any():
        return math.nan
    return float(batch.t[int(np.argmin(np.where(starts, per_sample[clause], np.inf)))])


def plateau_margins_reference(
    t: np.ndarray, rates: np.ndarray, queries: np.ndarray, preset: str = "published"
) -> np.ndarray:
    """:func:`plateau_margins` by the plain reference evaluator and loops (the oracle of the
    differential test): the spec's exports sample by sample, then the smallest margin."""
    from quadsweep.stl.reference import evaluate_reference

    x, q = _axis_traces(rates, queries)
    values = observer_params(preset)
    spec = load_spec(SPEC_PATH, values)
    batch = TraceBatch(t, {"x": x, "q": q}, {"x": -math.inf, "q": -math.inf})
    terms = {k: evaluate_reference(spec.exports[k], batch, robust=k == "reach") for k in _MARGIN_EXPORTS}
    evaluated = _evaluated(batch.t, values)
    out = np.full((x.shape[0], 3), math.inf)
    for k in range(x.shape[0]):
        for i in range(x.shape[1]):
            if not (evaluated[i] and terms["becomes_stable"][k, i]):
                continue
            size = abs(terms["step"][k, i])
            margins = (
                values["alpha"] * size - terms["overshoot"][k, i],
                values["beta"] * size - terms["offset"][k, i],
                terms["reach"][k, i],
            )
            for c in range(3):
                out[k, c] = min(out[k, c], margins[c])
    return out.reshape(-1, 3, 3)


def observe(
    t: np.ndarray,
    rates: np.ndarray,
    queries: np.ndarray,
    preset: str = "published",
    params: dict[str, float] | None = None,
) -> dict[str, np.ndarray]:
    """Observer statistics for a batch: t [n], rates and queries [n_episodes, n, 3].

    Returns columns of length n_episodes * 3 (row = episode * 3 + axis): ``episode``,
    ``axis`` (0, 1, 2 for p, q, r), :data:`STAT_NAMES` (nan where a statistic has no value)
    and :data:`ROBUSTNESS_NAMES` (the minimum robustness over the evaluated samples).
    Properties are evaluated at the samples with ``t - t[0] > eps`` and ``t[-1] - t > T``
    (enough look-back and look-ahead), as on the original platform.
    """
    x, q = _axis_traces(rates, queries)
    values = observer_params(preset, params)
    compiled = _compiled(tuple(sorted(values.items())))
    n_ep = x.shape[0] // 3
    batch = TraceBatch(t, {"x": x, "q": q}, {"x": -math.inf, "q": -math.inf})
    result = compiled.evaluate(batch)
    evaluated = _evaluated(batch.t, values)
    stats = np.empty((n_ep * 3, len(STAT_NAMES) + len(ROBUSTNESS_NAMES)))
    _statistics(
        *(result[name] for name in (*_TERMS, *_PROPERTIES)),
        evaluated,
        values["alpha"],
        values["beta"],
        stats,
    )
    out: dict[str, np.ndarray] = {
        "episode": np.repeat(np.arange(n_ep), 3),
        "axis": np.tile(np.arange(3), n_ep),
    }
    counts = {N_STABLE_PLATEAUS, OFFSET_VIOLATIONS, OVERSHOOT_VIOLATIONS, RISING_REACHED, RISING_NOT_REACHED}
    for i, name in enumerate(STAT_NAMES + ROBUSTNESS_NAMES):
        out[name] = stats[:, i].astype(np.int64) if name in counts else stats[:, i]
    return out


@njit(cache=True, error_model="numpy")
def _statistics(
    plateau, step, overshoot, offset, rise, ovs_rob, off_rob, rise_rob, evaluated, alpha, beta, out
):
    """One pass per trace over the observer outputs: the statistics in STAT_NAMES order,
    then the minimum robustness of the three properties over the evaluated samples."""
    for k in range(plateau.shape[0]):
        n_pl = off_v = ovs_v = reached = 0
        off_sum = ovs_sum = rise_sum = 0.0
        off_max = ovs_max = rise_max = -np.inf
        rob0 = rob1 = rob2 = np.inf
        for i in range(plateau.shape[1]):
            if not evaluated[i]:
                continue
            rob0 = min(rob0, ovs_rob[k, i])
            rob1 = min(rob1, off_rob[k, i])
            rob2 = min(rob2, rise_rob[k, i])
            if not plateau[k, i]:
                continue
            n_pl += 1
            size = abs(step[k, i])
            off_rel = 0.0
            if offset[k, i] > beta * size:
                off_v += 1
                off_rel = 100.0 * offset[k, i] / size
            ovs_rel = 0.0
            if overshoot[k, i] > alpha * size:
                ovs_v += 1
                ovs_rel = 100.0 * overshoot[k, i] / size
            off_sum += off_rel
            ovs_sum += ovs_rel
            off_max = max(off_max, off_rel)
            ovs_max = max(ovs_max, ovs_rel)
            if np.isfinite(rise[k, i]):
                reached += 1
                rise_sum += rise[k, i]
                rise_max = max(rise_max, rise[k, i])
        nan = np.nan
        out[k, 0] = n_pl
        out[k, 1] = off_v
        out[k, 2] = off_sum / n_pl if n_pl else nan
        out[k, 3] = off_max if n_pl else nan
        out[k, 4] = ovs_v
        out[k, 5] = ovs_sum / n_pl if n_pl else nan
        out[k, 6] = ovs_max if n_pl else nan
        out[k, 7] = reached
        out[k, 8] = n_pl - reached
        out[k, 9] = rise_sum / reached if reached else nan
        out[k, 10] = rise_max if reached else nan
        out[k, 11] = rob0
        out[k, 12] = rob1
        out[k, 13] = rob2


def table_columns(rows: dict[str, np.ndarray]) -> dict[str, float]:
    """The paper's nine columns from (episode, axis) rows, as the original aggregated them.

    OK rise = reached / (reached + not reached), OK offset = 1 - violations / plateaus, OK
    overshoot likewise (all x 100), each the mean over rows that saw a plateau; avg and max
    offset/overshoot are means of the per-row averages and maxima; rising-time avg and max
    are averaged over rows that reached at least once. nan when no row qualifies.
    """
    plateaus = np.asarray(rows[N_STABLE_PLATEAUS], dtype=float)
    has = plateaus > 0
    reached = np.asarray(rows[RISING_REACHED], dtype=float)
    tried = reached + np.asarray(rows[RISING_NOT_REACHED], dtype=float)

    def mean(values, mask):
        values = np.asarray(values, dtype=float)[mask]
        return float(values.mean()) if values.size else math.nan

    with np.errstate(all="ignore"):
        return {
            "ok_rise": mean(100 * reached / tried, tried > 0),
            "ok_offset": mean(100 * (1 - rows[OFFSET_VIOLATIONS] / plateaus), has),
            "ok_overshoot": mean(100 * (1 - rows[OVERSHOOT_VIOLATIONS] / plateaus), has),
            "avg_rise": mean(rows[RISE_AVG], reached > 0),
            "avg_offset": mean(rows[OFFSET_AVG], has),
            "avg_overshoot": mean(rows[OVERSHOOT_AVG], has),
            "max_rise": mean(rows[RISE_MAX], reached > 0),
            "max_offset": mean(rows[OFFSET_MAX], has),
            "max_overshoot": mean(rows[OVERSHOOT_MAX], has),
        }
