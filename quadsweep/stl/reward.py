"""A training reward from the attitude spec itself (``reward: stl``): at every control step,
the robustness margins of the clauses of ``specs/attitude.stl`` whose windows are open.

Each clause of the spec is a bound over a window after a plateau's start t0 (step s):

| clause | window (t - t0) | pointwise margin at t | the clause's robustness at t0 |
|---|---|---|---|
| overshoot | [0, T1] | ``alpha |s| - sign(s) (x - q)`` | min of the margins over the window |
| offset | [T1, T] | ``beta |s| - |x - q|`` | min of the margins over the window |
| rising | [0, T] | ``gamma |q| - |x - q|`` | max of the margins over the window |

so the per-step margins are the terms whose extremes the spec takes (a test checks the
extremes against the offline robustness of a recorded episode). Which windows are open, and
each one's step, depend only on the query, which a training episode draws whole at its
start: :meth:`StlReward.reset` evaluates the spec's ``step`` over it with the compiled
evaluator, once per episode, and opens each plateau's windows over the samples that the
evaluator's own ``On[a, b]`` covers from its start (:class:`quadsweep.stl.fast.Windows`: the sample in
force at t0 + a through the one in force at t0 + b, which on the 0.03 s control grid is not
the mirror image of a window looking back). The reward of a step is the mean over the three
axes of the smallest open clause's margin divided by its plateau's step ``|s|`` and clipped
to [-1, 1] (the conjunction's robust semantics, in units of the step the spec's tolerances
are fractions of); an axis with no open window gets the paper's term ``-|x - q| / pi``.
"""

from __future__ import annotations

import math

import numpy as np

from quadsweep.stl.fast import CompiledSpec, Windows
from quadsweep.stl.observers import SPEC_PATH, observer_params
from quadsweep.stl.parser import load_spec
from quadsweep.stl.signals import TraceBatch


def clause_margins(x: np.ndarray, q: np.ndarray, windows: np.ndarray, params: dict) -> np.ndarray:
    """Per-sample margins [..., 3 clauses] (NaN where a clause's window is closed) of rates
    ``x`` and queries ``q`` [...]; ``windows`` [..., 3]: the step of the plateau whose
    overshoot, offset and rising window is open there (0: none)."""
    ovs, off, rise = windows[..., 0], windows[..., 1], windows[..., 2]
    e = x - q
    out = np.full((*np.shape(x), 3), np.nan)
    out[..., 0] = np.where(ovs != 0, params["alpha"] * np.abs(ovs) - np.sign(ovs) * e, np.nan)
    out[..., 1] = np.where(off != 0, params["beta"] * np.abs(off) - np.abs(e), np.nan)
    out[..., 2] = np.where(rise != 0, params["gamma"] * np.abs(q) - np.abs(e), np.nan)
    return out


class StlReward:
    """The ``reward: stl`` of a training env (the env's ``EpisodeReward`` protocol)."""

    def __init__(self, preset: str = "published"):
        self.params = observer_params(preset)
        spec = load_spec(SPEC_PATH, self.params)
        self._spec = CompiledSpec({"step": spec.exports["step"]})
        self._windows = np.zeros((0, 3, 3))  # [sample, axis, clause]
        self._sizes = np.ones((0, 3, 3))

    def reset(self, query: np.ndarray, dt: float) -> None:
        """The open windows of an episode's query [K, 3], sampled every ``dt`` seconds."""
        q = np.ascontiguousarray(np.asarray(query, dtype=np.float64).T)  # one trace per axis
        t = dt * np.arange(q.shape[1])
        batch = TraceBatch(t, {"x": np.zeros_like(q), "q": q}, {"x": -math.inf, "q": -math.inf})
        step = self._spec.evaluate(batch)["step"]  # [3, K]: non-zero where a plateau starts
        windows = Windows(t)  # index in force at t_j + b, for each sample j
        t1 = windows.in_force(self.params["T1"])[1:] - 1
        tt = windows.in_force(self.params["T"])[1:] - 1
        self._windows = np.zeros((q.shape[1], 3, 3))  # [sample, axis, clause]
        for a, j in zip(*np.nonzero(step), strict=True):
            s = step[a, j]
            self._windows[j : t1[j] + 1, a, 0] = s  # On[0, T1]
            self._windows[t1[j] : tt[j] + 1, a, 1] = s  # On[T1, T]
            self._windows[j : tt[j] + 1, a, 2] = s  # F[0, T]
        self._sizes = np.where(self._windows != 0, np.abs(self._windows), 1.0)

    def margins(self, k: int, rates: np.ndarray, query: np.ndarray) -> np.ndarray:
        """The clause margins [3 axes, 3 clauses] at sample k (NaN: closed)."""
        return clause_margins(np.asarray(rates), np.asarray(query), self._windows[k], self.params)

    def __call__(self, k: int, rates: np.ndarray, query: np.ndarray) -> float:
        """The reward of sample k: rates and query [3] at that sample."""
        scaled = np.clip(self.margins(k, rates, query) / self._sizes[k], -1.0, 1.0)
        open_ = ~np.isnan(scaled)
        worst = np.where(open_, scaled, np.inf).min(axis=1)
        paper = -np.abs(np.asarray(rates) - np.asarray(query)) / math.pi
        return float(np.mean(np.where(open_.any(axis=1), worst, np.maximum(paper, -1.0))))
