"""Disturbances: partial failure of motor 1, discrete ``1 - cos`` wind gusts, initial states.

Gust samplers (both alternate rest and gust segments, each U[0.1, 0.2] s long, starting with
rest, with a peak magnitude U(0, 10) m/s per gust, profile
``W(t) = a/2 (1 - cos(2 pi (t - t0) / len)) dir`` over a gust segment of length len):
- ``original``: the direction is a normalised uniform vector of [-1, 1]^3, redrawn for every
  segment; the wind observation is the instantaneous unit vector and norm (zeros at rest).
- ``paper``: the direction is uniform on the sphere and fixed for the episode, as the paper's
  discrete gusts from a fixed direction; the wind observation is the direction and the peak
  magnitude of the current or next gust (what a ground station could announce).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from env.params import ModelPreset, check_failure_factor

SEGMENT_S = (0.1, 0.2)
GUST_PEAK = (0.0, 10.0)


class GustSchedule(NamedTuple):
    starts: np.ndarray  # [G] gust start times (s)
    lengths: np.ndarray  # [G] gust durations (s)
    peaks: np.ndarray  # [G] peak magnitudes (m/s)
    directions: np.ndarray  # [G, 3] unit vectors, inertial frame
    sampler: str


def sample_failure_factor(rng: np.random.Generator, preset: ModelPreset) -> float:
    lo, hi = preset.failure_range
    return check_failure_factor(lo if lo == hi else float(rng.uniform(lo, hi)))


def _unit(v: np.ndarray) -> np.ndarray:
    norm = float(np.linalg.norm(v))
    return v / norm if norm > 0 else np.array([1.0, 0.0, 0.0])


def sample_gusts(rng: np.random.Generator, sampler: str, horizon: float) -> GustSchedule:
    """The gust segments of one episode of length ``horizon``."""
    if sampler not in ("paper", "original"):
        raise ValueError(f"gust sampler: unknown value {sampler!r}; expected one of paper, original")
    fixed = _unit(rng.standard_normal(3)) if sampler == "paper" else None
    starts, lengths, peaks, dirs = [], [], [], []
    t = 0.0
    while t < horizon:
        t += rng.uniform(*SEGMENT_S)  # rest
        length = rng.uniform(*SEGMENT_S)
        peak = rng.uniform(*GUST_PEAK)
        direction = fixed if fixed is not None else _unit(rng.uniform(-1.0, 1.0, 3))
        if t < horizon:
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


def sample_initial_states(rng: np.random.Generator, n: int) -> np.ndarray:
    """Initial states [n, 10]: z U[0,1], u,v,w U[-1,1], phi,theta U[-0.3,0.3], psi U[-1,1],
    p = q = r = 0."""
    x = np.zeros((n, 10))
    x[:, 0] = rng.uniform(0.0, 1.0, n)
    x[:, 1:4] = rng.uniform(-1.0, 1.0, (n, 3))
    x[:, 4:6] = rng.uniform(-0.3, 0.3, (n, 2))
    x[:, 6] = rng.uniform(-1.0, 1.0, n)
    return x
