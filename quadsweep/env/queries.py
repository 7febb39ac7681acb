"""Query (target rate) signals: the evaluation classes and the training modes.

Evaluation: for each axis independently, a first amplitude ``a0 ~ A`` at t = 0, then pairs
(d, a) drawn from (D, A), both redrawn until ``|a - a_prev| <= max_step`` and
``|I + d a| <= pi/4`` (I accumulates ``d a``: the running-integral filter that keeps Euler
angles away from singular values); the new amplitude starts at ``t_prev + d``; stop once
t >= horizon. The query is read at the control grid ``0.03 i`` with previous-value
interpolation (so every change moves to the next grid point), and the value at the last
grid point before the horizon's final control period holds to the end.

All randomness comes from a ``numpy.random.Generator``: the same seed gives the same
queries on any machine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from quadsweep.env.errors import InputError
from quadsweep.env.params import CONTROL_DT

INTEGRAL_LIMIT = math.pi / 4


@dataclass(frozen=True)
class QueryClass:
    name: str
    amplitude: tuple[float, float]
    duration: tuple[float, float]
    max_step: float


QUERY_CLASSES: dict[str, QueryClass] = {
    "easy": QueryClass("easy", (-0.2, 0.2), (0.5, 0.8), 0.3),
    "medium": QueryClass("medium", (-0.4, 0.4), (0.2, 0.5), 0.6),
    "hard": QueryClass("hard", (-0.6, 0.6), (0.1, 0.2), 0.9),
}
TRAIN_QUERY_MODES: tuple[str, ...] = ("original", "paper", "multi_axis")
TRAIN_AMPLITUDE = (-0.6, 0.6)
TRAIN_PLATEAU = (0.1, 1.0)


def get_query_class(name: str) -> QueryClass:
    try:
        return QUERY_CLASSES[name]
    except KeyError:
        raise InputError(
            f"query_class: unknown value {name!r}; expected one of {', '.join(QUERY_CLASSES)}"
        ) from None


def n_control_steps(horizon: float) -> int:
    """Control steps of an episode that ends once t > horizon: 34 for 1 s, 667 for 20 s."""
    return int(math.floor(horizon / CONTROL_DT + 1e-9)) + 1


def n_grid_points(horizon: float) -> int:
    """Points of the query grid ``0.03 i`` strictly before the horizon's last control step."""
    return n_control_steps(horizon) - 1


class Breakpoints(NamedTuple):
    times: np.ndarray  # [M], increasing, times[0] == 0
    values: np.ndarray  # [M]


def sample_axis_breakpoints(rng: np.random.Generator, cls: QueryClass, horizon: float) -> Breakpoints:
    """One axis of an evaluation query, as breakpoints of a piecewise-constant signal."""
    times, values = [0.0], [rng.uniform(*cls.amplitude)]
    t, integral = 0.0, 0.0
    while True:
        while True:
            d = rng.uniform(*cls.duration)
            a = rng.uniform(*cls.amplitude)
            if abs(a - values[-1]) <= cls.max_step and abs(integral + d * a) <= INTEGRAL_LIMIT:
                break
        integral += d * a
        t += d
        if t >= horizon:
            break
        times.append(t)
        values.append(a)
    return Breakpoints(np.array(times), np.array(values))


def plateaus_to_fill(cls: QueryClass, horizon: float) -> int:
    """The most plateaus after the first that one axis of a ``horizon`` query can hold."""
    return int(math.ceil(horizon / cls.duration[0])) + 1


def unit_dims(cls: QueryClass, horizon: float) -> int:
    """Coordinates of one axis in :func:`axis_breakpoints_from_unit`: the first amplitude,
    then a (duration, amplitude) pair per plateau."""
    return 1 + 2 * plateaus_to_fill(cls, horizon)


def axis_breakpoints_from_unit(
    u: np.ndarray, cls: QueryClass, horizon: float, min_step: float = 0.0
) -> Breakpoints:
    """One axis of a query from a point of the unit cube (a search's parameters).

    | coordinate | maps to |
    |---|---|
    | ``u[0]`` | the first amplitude, in ``cls.amplitude`` |
    | ``u[2i + 1]`` | plateau i's duration, in ``cls.duration`` |
    | ``u[2i + 2]`` | plateau i's amplitude, linearly onto the amplitudes the sampler allows |

    The sampler redraws an amplitude until ``|a - a_prev| <= max_step`` and ``|I + d a| <=
    pi/4``; here the coordinate is mapped onto that interval instead (never empty when the
    amplitude range holds 0), so every point is a query the sampler could draw and every
    query it can draw is a point. ``min_step`` also keeps each change at least that large
    (the interval less ``(a_prev - min_step, a_prev + min_step)``; where the integral filter
    leaves nothing outside it, the allowed amplitude farthest from ``a_prev``). Coordinates
    past the horizon are unused."""
    u = np.asarray(u, dtype=np.float64)
    if u.shape != (unit_dims(cls, horizon),):
        raise InputError(
            f"query parameters: expected {unit_dims(cls, horizon)} per axis, got shape {u.shape}"
        )
    lo, hi = cls.amplitude
    times, values = [0.0], [lo + (hi - lo) * u[0]]
    t, integral = 0.0, 0.0
    for i in range(plateaus_to_fill(cls, horizon)):
        d = cls.duration[0] + (cls.duration[1] - cls.duration[0]) * u[2 * i + 1]
        prev = values[-1]
        low = max(lo, prev - cls.max_step, (-INTEGRAL_LIMIT - integral) / d)
        high = min(hi, prev + cls.max_step, (INTEGRAL_LIMIT - integral) / d)
        below = max(0.0, min(high, prev - min_step) - low)  # [low, prev - min_step]
        above = max(0.0, high - max(low, prev + min_step))  # [prev + min_step, high]
        x = u[2 * i + 2] * (below + above)
        if below + above > 0.0:
            a = low + x if x <= below else max(low, prev + min_step) + (x - below)
        else:  # nothing far enough: the farthest allowed
            a = low if prev - low >= high - prev else high
        integral += d * a
        t += d
        if t >= horizon:
            break
        times.append(t)
        values.append(a)
    return Breakpoints(np.array(times), np.array(values))


def narrowed(
    cls: QueryClass, amplitude: tuple[float, float] | None, duration: tuple[float, float] | None
) -> QueryClass:
    """``cls`` with a search's narrower amplitude and duration ranges; an error naming the
    field for a range outside the class's (or an amplitude range without 0: the integral
    filter needs it)."""
    out = cls
    for field, given, own in (("amplitude", amplitude, cls.amplitude), ("duration", duration, cls.duration)):
        if given is None:
            continue
        lo, hi = (float(v) for v in given)
        if not (own[0] <= lo <= hi <= own[1]):
            raise InputError(
                f"{field}: [{lo:g}, {hi:g}] is outside the {cls.name} class's [{own[0]:g}, {own[1]:g}]"
            )
        if field == "amplitude" and not lo <= 0.0 <= hi:
            raise InputError(
                f"amplitude: [{lo:g}, {hi:g}] must hold 0 (the query's integral filter needs it)"
            )
        out = QueryClass(
            out.name,
            (lo, hi) if field == "amplitude" else out.amplitude,
            (lo, hi) if field == "duration" else out.duration,
            out.max_step,
        )
    return out


def on_control_grid(bp: Breakpoints, horizon: float) -> np.ndarray:
    """Values at each control step: previous-value interpolation on the grid ``0.03 i``."""
    k = n_control_steps(horizon)
    grid = CONTROL_DT * np.minimum(np.arange(k), n_grid_points(horizon) - 1)
    return bp.values[np.searchsorted(bp.times, grid, side="right") - 1]


def sample_queries(seed: int, n: int, query_class: str = "easy", horizon: float = 20.0) -> np.ndarray:
    """``n`` evaluation queries on all three axes: array [n, control steps, 3] (rad/s)."""
    if n <= 0:
        raise InputError(f"n: expected a positive number of queries, got {n}")
    cls = get_query_class(query_class)
    rng = np.random.default_rng(seed)
    out = np.empty((n, n_control_steps(horizon), 3))
    for i in range(n):
        for axis in range(3):
            out[i, :, axis] = on_control_grid(sample_axis_breakpoints(rng, cls, horizon), horizon)
    return out


def sample_training_query(
    rng: np.random.Generator, mode: str, horizon: float = 1.0, query_class: str = "easy"
) -> np.ndarray:
    """One training query [control steps, 3].

    - ``original``: one random axis gets U(-0.6, 0.6) for the whole episode, the others 0.
    - ``paper``: one random axis gets a U(-0.6, 0.6) plateau of U(0.1, 1) s, then 0.
    - ``multi_axis``: every axis an independent evaluation-style query of ``query_class``.
    """
    k = n_control_steps(horizon)
    out = np.zeros((k, 3))
    if mode == "multi_axis":
        cls = get_query_class(query_class)
        for axis in range(3):
            out[:, axis] = on_control_grid(sample_axis_breakpoints(rng, cls, horizon), horizon)
    elif mode in ("original", "paper"):
        axis = int(rng.integers(3))
        amplitude = rng.uniform(*TRAIN_AMPLITUDE)
        if mode == "original":
            out[:, axis] = amplitude
        else:
            duration = rng.uniform(*TRAIN_PLATEAU)
            out[:, axis] = np.where(CONTROL_DT * np.arange(k) < duration, amplitude, 0.0)
    else:
        raise InputError(
            f"query_mode: unknown value {mode!r}; expected one of {', '.join(TRAIN_QUERY_MODES)}"
        )
    return out
