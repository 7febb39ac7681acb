"""Disturbances: discrete ``1 - cos`` wind gusts and initial states.

Both gust samplers alternate rest and gust segments, starting with rest, with the profile
``W(t) = a/2 (1 - cos(2 pi (t - t0) / len)) dir`` over a gust of length len and peak a; the
severity ``s`` is the largest peak (m/s).

| sampler | rest (s) | gust length (s) | peak a | direction |
|---|---|---|---|---|
| ``original`` | U[0.1, 0.2] | U[0.1, 0.2] | U(0, s) | normalised U[-1, 1]^3, redrawn per segment |
| ``paper`` | U[1, 3] | U[0.5, 1.5] | U(s/2, s) | uniform on the sphere, fixed per episode |

``original`` is what its code did: about 67 gusts per 20 s, continuous turbulence rather
than discrete gusts. ``paper`` follows the paper's discrete gusts from a fixed direction,
with the timing of a certification-style ``1 - cos`` discrete gust scaled to a 92 mm
vehicle: a gust lasts about one query plateau (0.5-0.8 s in the easy class), so it hits
some plateaus and spares others, and the rests keep the gusts discrete (about 7 per 20 s).

Wind observation: ``original``, the instantaneous unit vector and norm (zeros at rest);
``paper``, the direction and the peak of the current or next gust (what a ground station
could announce).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from quadsweep.env.errors import InputError


class GustShape(NamedTuple):
    rest_s: tuple[float, float]
    length_s: tuple[float, float]
    peak_fraction: tuple[float, float]  # of the severity
    fixed_direction: bool

    @property
    def bounds(self) -> np.ndarray:
        return np.array([*self.rest_s, *self.length_s, *self.peak_fraction])


GUST_SHAPES: dict[str, GustShape] = {
    "original": GustShape((0.1, 0.2), (0.1, 0.2), (0.0, 1.0), False),
    "paper": GustShape((1.0, 3.0), (0.5, 1.5), (0.5, 1.0), True),
}
_BOUNDS = {name: shape.bounds for name, shape in GUST_SHAPES.items()}  # built once: resets are hot


class GustSchedule(NamedTuple):
    starts: np.ndarray  # [G] gust start times (s)
    lengths: np.ndarray  # [G] gust durations (s)
    peaks: np.ndarray  # [G] peak magnitudes (m/s)
    directions: np.ndarray  # [G, 3] unit vectors, inertial frame
    sampler: str


_BLOCK = 16  # gusts drawn per generator call: columns rest, length, peak, direction noise (3)


@njit(cache=True)
def _gusts_from_block(u, end, horizon, shape, peak_max, fixed, per_gust, starts, lengths, peaks, dirs):
    """Turn one block of uniforms u [B, 6] into gusts, kept while the last gust ended before
    the horizon, written into starts, lengths, peaks [B] and dirs [B, 3]; returns (kept, new
    end). ``shape`` = (rest lo, hi, length lo, hi, peak fraction lo, hi). The direction is
    ``fixed`` [3], or with ``per_gust`` one per gust from u[:, 3:]; both are normalised here."""
    n = 0
    for i in range(u.shape[0]):
        rest = shape[0] + (shape[1] - shape[0]) * u[i, 0]
        length = shape[2] + (shape[3] - shape[2]) * u[i, 1]
        if end < horizon:
            starts[n] = end + rest
            lengths[n] = length
            peaks[n] = peak_max * (shape[4] + (shape[5] - shape[4]) * u[i, 2])
            if per_gust:
                dx, dy, dz = 2.0 * u[i, 3] - 1.0, 2.0 * u[i, 4] - 1.0, 2.0 * u[i, 5] - 1.0
            else:
                dx, dy, dz = fixed[0], fixed[1], fixed[2]
            norm = math.sqrt(dx * dx + dy * dy + dz * dz)
            if norm == 0.0:
                dx, dy, dz, norm = 1.0, 0.0, 0.0, 1.0
            dirs[n, 0], dirs[n, 1], dirs[n, 2] = dx / norm, dy / norm, dz / norm
            n += 1
        end += rest + length
    return n, end


def sample_gusts(rng: np.random.Generator, sampler: str, horizon: float, peak_max: float) -> GustSchedule:
    """The gust segments of one episode of length ``horizon``, peaks up to ``peak_max`` m/s.

    Gusts come in blocks of a fixed size, drawn until one starts past the horizon (kept: the
    next gust is announced in the observation), so a shorter episode's gusts are a prefix of
    a longer one's drawn from the same generator state."""
    if sampler not in GUST_SHAPES:
        raise InputError(f"gust sampler: unknown value {sampler!r}; expected one of {', '.join(GUST_SHAPES)}")
    shape = GUST_SHAPES[sampler]
    fixed = rng.standard_normal(3) if shape.fixed_direction else np.zeros(3)
    bounds = _BOUNDS[sampler]
    parts, end = [], 0.0
    while end < horizon:
        cols = np.empty(3 * _BLOCK), np.empty((_BLOCK, 3))
        s, ln, pk = cols[0][:_BLOCK], cols[0][_BLOCK : 2 * _BLOCK], cols[0][2 * _BLOCK :]
        n, end = _gusts_from_block(
            rng.random((_BLOCK, 6)),
            end,
            horizon,
            bounds,
            peak_max,
            fixed,
            not shape.fixed_direction,
            s,
            ln,
            pk,
            cols[1],
        )
        parts.append((s[:n], ln[:n], pk[:n], cols[1][:n]))
    if len(parts) > 1:
        parts = [tuple(np.concatenate(arrays) for arrays in zip(*parts, strict=True))]
    return GustSchedule(*parts[0], sampler)


def gusts_to_fill(sampler: str, horizon: float) -> int:
    """The most gusts (with their rests) that start within ``horizon``, plus the announced one."""
    shape = GUST_SHAPES[sampler]
    return int(math.ceil(horizon / (shape.rest_s[0] + shape.length_s[0]))) + 1


def gust_unit_dims(sampler: str, horizon: float) -> int:
    """Coordinates of :func:`gusts_from_unit`: a direction (3), then 6 per gust."""
    return 3 + 6 * gusts_to_fill(sampler, horizon)


def gusts_from_unit(u: np.ndarray, sampler: str, horizon: float, peak_max: float) -> GustSchedule:
    """A gust schedule from a point of the unit cube (a search's parameters).

    | coordinate | maps to |
    |---|---|
    | ``u[0:3]`` | the fixed direction, ``2 u - 1`` normalised (samplers with one direction) |
    | ``u[3 + 6 i : 9 + 6 i]`` | gust i: rest, length, peak fraction, its own direction (3) |

    The same compiled block reader as :func:`sample_gusts` turns them into gusts, so the
    support is the sampler's: rests, lengths and peaks within its table, any direction."""
    if sampler not in GUST_SHAPES:
        raise InputError(f"gust sampler: unknown value {sampler!r}; expected one of {', '.join(GUST_SHAPES)}")
    u = np.asarray(u, dtype=np.float64)
    if u.shape != (gust_unit_dims(sampler, horizon),):
        raise InputError(f"gust parameters: expected {gust_unit_dims(sampler, horizon)}, got shape {u.shape}")
    shape = GUST_SHAPES[sampler]
    block = np.ascontiguousarray(u[3:].reshape(-1, 6))
    b = block.shape[0]
    starts, lengths, peaks, dirs = np.empty(b), np.empty(b), np.empty(b), np.empty((b, 3))
    fixed = 2.0 * u[:3] - 1.0 if shape.fixed_direction else np.zeros(3)
    n, _ = _gusts_from_block(
        block,
        0.0,
        horizon,
        _BOUNDS[sampler],
        peak_max,
        fixed,
        not shape.fixed_direction,
        starts,
        lengths,
        peaks,
        dirs,
    )
    return GustSchedule(starts[:n].copy(), lengths[:n].copy(), peaks[:n].copy(), dirs[:n].copy(), sampler)


# The compiled path: one pass over increasing times with a moving gust index.
_VELOCITY, _ANNOUNCED, _INSTANTANEOUS = 0, 1, 2  # what _gust_pass writes into out [T, 3 or 4]


@njit(cache=True)
def _gust_pass(starts, lengths, peaks, dirs, times, mode, out):
    """| mode | out row at time t |
    |---|---|
    | 0 velocity | the wind vector W_a(t) [3] |
    | 1 announced | direction [3] and peak [1] of the gust in progress, else of the next one |
    | 2 instantaneous | unit vector [3] and norm [1] of W_a(t) (zeros at rest) |

    ``times`` must be increasing; gust i is in progress over [starts[i], starts[i] + lengths[i]]."""
    n_gusts = starts.shape[0]
    g = -1  # the last gust started at or before t
    for k in range(times.shape[0]):
        t = times[k]
        while g + 1 < n_gusts and starts[g + 1] <= t:
            g += 1
        active = g >= 0 and t <= starts[g] + lengths[g]
        for c in range(out.shape[1]):
            out[k, c] = 0.0
        if mode == _ANNOUNCED:
            nxt = g if active else g + 1
            if nxt < n_gusts:
                for c in range(3):
                    out[k, c] = dirs[nxt, c]
                out[k, 3] = peaks[nxt]
            continue
        if not active:
            continue
        mag = 0.5 * peaks[g] * (1.0 - math.cos(2.0 * math.pi * (t - starts[g]) / lengths[g]))
        if mode == _VELOCITY:
            for c in range(3):
                out[k, c] = mag * dirs[g, c]
        elif mag > 0.0:
            norm = abs(mag) * math.sqrt(dirs[g, 0] ** 2 + dirs[g, 1] ** 2 + dirs[g, 2] ** 2)
            for c in range(3):
                out[k, c] = mag * dirs[g, c] / norm
            out[k, 3] = norm


@njit(cache=True)
def _episode_signals(starts, lengths, peaks, dirs, sim_times, ctl_times, mode, wind, features):
    """Both signals of an episode in one call: the wind at ``sim_times``, the observed wind
    (``mode``) at ``ctl_times``."""
    _gust_pass(starts, lengths, peaks, dirs, sim_times, _VELOCITY, wind)
    _gust_pass(starts, lengths, peaks, dirs, ctl_times, mode, features)


def episode_signals(
    schedule: GustSchedule,
    sim_times: np.ndarray,
    ctl_times: np.ndarray,
    wind: np.ndarray | None = None,
    features: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(:func:`wind_velocity` at sim_times, :func:`wind_features` at ctl_times), in one pass;
    written into ``wind`` [T, 3] and ``features`` [K, 4] when given (a batch's rows)."""
    s = schedule
    wind = np.empty((sim_times.size, 3)) if wind is None else wind
    features = np.empty((ctl_times.size, 4)) if features is None else features
    mode = _INSTANTANEOUS if s.sampler == "original" else _ANNOUNCED
    _episode_signals(s.starts, s.lengths, s.peaks, s.directions, sim_times, ctl_times, mode, wind, features)
    return wind, features


def _signals(schedule: GustSchedule, times: np.ndarray, mode: int, width: int) -> np.ndarray:
    out = np.empty((np.size(times), width))
    s = schedule  # sample_gusts builds contiguous float64 arrays
    _gust_pass(s.starts, s.lengths, s.peaks, s.directions, np.asarray(times, dtype=np.float64), mode, out)
    return out


def wind_velocity(schedule: GustSchedule, times: np.ndarray) -> np.ndarray:
    """Absolute wind W_a [T, 3] (m/s, inertial frame) at the increasing ``times``."""
    return _signals(schedule, times, _VELOCITY, 3)


def wind_features(schedule: GustSchedule, times: np.ndarray) -> np.ndarray:
    """The wind part of the observation [T, 4] at the increasing ``times``: direction (3) and
    magnitude (1), as the sampler's table says."""
    mode = _INSTANTANEOUS if schedule.sampler == "original" else _ANNOUNCED
    return _signals(schedule, times, mode, 4)


# The plain reference of the two functions above (the differential tests' oracle).


def _gust_index(schedule: GustSchedule, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index of the last gust started at or before each time, and whether it is still on."""
    i = np.searchsorted(schedule.starts, times, side="right") - 1
    safe = np.clip(i, 0, max(len(schedule.starts) - 1, 0))
    active = (i >= 0) & (len(schedule.starts) > 0)
    if len(schedule.starts):
        active &= times <= schedule.starts[safe] + schedule.lengths[safe]
    return safe, active


def wind_velocity_reference(schedule: GustSchedule, times: np.ndarray) -> np.ndarray:
    """Absolute wind W_a [T, 3] (m/s, inertial frame) at the given times (plain numpy)."""
    times = np.asarray(times, dtype=float)
    out = np.zeros((times.size, 3))
    if not len(schedule.starts):
        return out
    i, active = _gust_index(schedule, times)
    phase = (times - schedule.starts[i]) / schedule.lengths[i]
    mag = 0.5 * schedule.peaks[i] * (1.0 - np.cos(2.0 * np.pi * phase))
    out[active] = (mag[:, None] * schedule.directions[i])[active]
    return out


def wind_features_reference(schedule: GustSchedule, times: np.ndarray) -> np.ndarray:
    """The wind part of the observation [T, 4]: direction (3) and magnitude (1) (plain numpy)."""
    times = np.asarray(times, dtype=float)
    out = np.zeros((times.size, 4))
    if schedule.sampler == "original":
        w = wind_velocity_reference(schedule, times)
        norm = np.linalg.norm(w, axis=1)
        on = norm > 0
        out[on, :3] = w[on] / norm[on, None]
        out[:, 3] = norm
    elif len(schedule.starts):
        i, active = _gust_index(schedule, times)
        nxt = np.where(active, i, np.searchsorted(schedule.starts, times, side="right"))
        has = nxt < len(schedule.starts)
        nxt = np.minimum(nxt, len(schedule.starts) - 1)
        out[has, :3] = schedule.directions[nxt][has]
        out[has, 3] = schedule.peaks[nxt][has]
    return out


_INITIAL_LOW = np.array([0.0, -1.0, -1.0, -1.0, -0.3, -0.3, -1.0, 0.0, 0.0, 0.0])
_INITIAL_HIGH = np.array([1.0, 1.0, 1.0, 1.0, 0.3, 0.3, 1.0, 0.0, 0.0, 0.0])


def sample_initial_state(rng: np.random.Generator) -> np.ndarray:
    """An initial state [10]: z U[0,1], u,v,w U[-1,1], phi,theta U[-0.3,0.3], psi U[-1,1],
    p = q = r = 0 (one generator call)."""
    return rng.uniform(_INITIAL_LOW, _INITIAL_HIGH)


INITIAL_STATE_DIMS = 10


def initial_state_from_unit(u: np.ndarray) -> np.ndarray:
    """An initial state [10] from a point of the unit cube: each coordinate linearly onto
    :func:`sample_initial_state`'s range (the rates' range is 0)."""
    u = np.asarray(u, dtype=np.float64)
    if u.shape != (INITIAL_STATE_DIMS,):
        raise InputError(f"initial state parameters: expected {INITIAL_STATE_DIMS}, got shape {u.shape}")
    return _INITIAL_LOW + (_INITIAL_HIGH - _INITIAL_LOW) * u
