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

from typing import NamedTuple

import numpy as np


class GustShape(NamedTuple):
    rest_s: tuple[float, float]
    length_s: tuple[float, float]
    peak_fraction: tuple[float, float]  # of the severity
    fixed_direction: bool


GUST_SHAPES: dict[str, GustShape] = {
    "original": GustShape((0.1, 0.2), (0.1, 0.2), (0.0, 1.0), False),
    "paper": GustShape((1.0, 3.0), (0.5, 1.5), (0.5, 1.0), True),
}


class GustSchedule(NamedTuple):
    starts: np.ndarray  # [G] gust start times (s)
    lengths: np.ndarray  # [G] gust durations (s)
    peaks: np.ndarray  # [G] peak magnitudes (m/s)
    directions: np.ndarray  # [G, 3] unit vectors, inertial frame
    sampler: str


def _unit(v: np.ndarray) -> np.ndarray:
    norm = float(np.linalg.norm(v))
    return v / norm if norm > 0 else np.array([1.0, 0.0, 0.0])


def sample_gusts(rng: np.random.Generator, sampler: str, horizon: float, peak_max: float) -> GustSchedule:
    """The gust segments of one episode of length ``horizon``, peaks up to ``peak_max`` m/s."""
    if sampler not in GUST_SHAPES:
        raise ValueError(f"gust sampler: unknown value {sampler!r}; expected one of {', '.join(GUST_SHAPES)}")
    shape = GUST_SHAPES[sampler]
    fixed = _unit(rng.standard_normal(3)) if shape.fixed_direction else None
    starts, lengths, peaks, dirs = [], [], [], []
    t = 0.0
    while t < horizon:
        t += rng.uniform(*shape.rest_s)
        length = rng.uniform(*shape.length_s)
        peak = peak_max * rng.uniform(*shape.peak_fraction)
        direction = fixed if fixed is not None else _unit(rng.uniform(-1.0, 1.0, 3))
        # Kept even when it starts past the horizon: the next gust is announced in the
        # observation, and must not depend on how long the episode is.
        starts.append(t)
        lengths.append(length)
        peaks.append(peak)
        dirs.append(direction)
        t += length
    return GustSchedule(
        np.array(starts), np.array(lengths), np.array(peaks), np.array(dirs).reshape(-1, 3), sampler
    )


def _gust_index(schedule: GustSchedule, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index of the last gust started at or before each time, and whether it is still on."""
    i = np.searchsorted(schedule.starts, times, side="right") - 1
    safe = np.clip(i, 0, max(len(schedule.starts) - 1, 0))
    active = (i >= 0) & (len(schedule.starts) > 0)
    if len(schedule.starts):
        active &= times <= schedule.starts[safe] + schedule.lengths[safe]
    return safe, active


def wind_velocity(schedule: GustSchedule, times: np.ndarray) -> np.ndarray:
    """Absolute wind W_a [T, 3] (m/s, inertial frame) at the given times."""
    times = np.asarray(times, dtype=float)
    out = np.zeros((times.size, 3))
    if not len(schedule.starts):
        return out
    i, active = _gust_index(schedule, times)
    phase = (times - schedule.starts[i]) / schedule.lengths[i]
    mag = 0.5 * schedule.peaks[i] * (1.0 - np.cos(2.0 * np.pi * phase))
    out[active] = (mag[:, None] * schedule.directions[i])[active]
    return out


def wind_features(schedule: GustSchedule, times: np.ndarray) -> np.ndarray:
    """The wind part of the observation [T, 4]: direction (3) and magnitude (1)."""
    times = np.asarray(times, dtype=float)
    out = np.zeros((times.size, 4))
    if schedule.sampler == "original":
        w = wind_velocity(schedule, times)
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


def sample_initial_state(rng: np.random.Generator) -> np.ndarray:
    """An initial state [10]: z U[0,1], u,v,w U[-1,1], phi,theta U[-0.3,0.3], psi U[-1,1],
    p = q = r = 0."""
    x = np.zeros(10)
    x[0] = rng.uniform(0.0, 1.0)
    x[1:4] = rng.uniform(-1.0, 1.0, 3)
    x[4:6] = rng.uniform(-0.3, 0.3, 2)
    x[6] = rng.uniform(-1.0, 1.0)
    return x
