"""Traces as the evaluators see them: shared sample times, batched signals, defaults.

A signal is piecewise constant and right-continuous, given by its values at the sample
times ``t`` (its breakpoints); before the first sample it reads its default (-inf unless
told otherwise, as the original platform's queries); after the last sample the last value
holds. Times are compared with tolerance :data:`TIME_TOL`, since sample times carry float
error (0.060000000000000005).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from quadsweep.stl.errors import InputError

TIME_TOL = 1e-9


@dataclass(frozen=True)
class TraceBatch:
    """n_traces traces sharing sample times ``t`` [n]; each signal is [n_traces, n]."""

    t: np.ndarray
    signals: dict[str, np.ndarray]
    defaults: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=np.float64)
        object.__setattr__(self, "t", t)
        if t.ndim != 1 or t.size == 0:
            raise InputError(f"column t: expected a non-empty 1-D array of times, got shape {t.shape}")
        bad = np.flatnonzero(~np.isfinite(t))
        if bad.size:
            raise InputError(f"column t, row {bad[0]}: time is not finite ({t[bad[0]]})")
        steps = np.diff(t)
        bad = np.flatnonzero(steps <= 0)
        if bad.size:
            kind = "duplicate" if steps[bad[0]] == 0 else "unsorted"
            raise InputError(
                f"column t, row {bad[0] + 1}: {kind} time {t[bad[0] + 1]!r} after {t[bad[0]]!r}; "
                "times must be strictly increasing"
            )
        fixed = {}
        n_traces = None
        for name, values in self.signals.items():
            v = np.asarray(values, dtype=np.float64)
            if v.ndim == 1:
                v = v[None, :]
            if v.ndim != 2 or v.shape[1] != t.size:
                raise InputError(
                    f"column {name}: expected {t.size} samples to match column t, got shape {v.shape}"
                )
            if n_traces is not None and v.shape[0] != n_traces:
                raise InputError(f"column {name}: {v.shape[0]} traces, other columns have {n_traces}")
            n_traces = v.shape[0]
            nan = np.argwhere(np.isnan(v))
            if nan.size:
                trace, row = nan[0]
                where = f"trace {trace}, row {row}" if v.shape[0] > 1 else f"row {row}"
                raise InputError(f"column {name}, {where}: value is NaN")
            fixed[name] = v
        object.__setattr__(self, "signals", fixed)

    @property
    def n_traces(self) -> int:
        return next(iter(self.signals.values())).shape[0] if self.signals else 1

    def default(self, name: str) -> float:
        return float(self.defaults.get(name, -math.inf))

    def require(self, names: set[str]) -> None:
        """Fail, naming the missing columns, unless every signal in names is present."""
        missing = sorted(names - set(self.signals) - {"t"})
        if missing:
            raise InputError(
                f"trace: missing signal column(s) {', '.join(missing)}; "
                f"the trace has {', '.join(['t', *self.signals]) or 'none'}"
            )


def resample_breakpoints(
    bp_times: np.ndarray, bp_values: np.ndarray, t: np.ndarray, default: float = -math.inf
) -> np.ndarray:
    """Right-continuous step function of breakpoints read at times t (default before the
    first breakpoint; of equal breakpoint times the later wins)."""
    idx = np.searchsorted(np.asarray(bp_times), np.asarray(t) + TIME_TOL, side="right") - 1
    values = np.asarray(bp_values, dtype=np.float64)
    out = np.where(idx >= 0, values[np.clip(idx, 0, None)] if values.size else default, default)
    return out.astype(np.float64)
