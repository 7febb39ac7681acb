"""The reference evaluator: the paper's definitions transcribed directly, one sample at a time.

Obviously correct and slow; the oracle for :mod:`quadsweep.stl.fast`. Sample 0 is a virtual sample
at t = -inf holding each signal's default (what a window reaching before the trace sees);
samples 1..n are the trace. A window [t+a, t+b] covers the samples in it and the sample in
force at t+a: indices L..R with L = in_force(t+a), R = in_force(t+b). The until family
looks for the first real sample in L..R (L standing for the instant t+a) where its
condition holds, in the standard semantics; aggregates until then run over [t, t'].
"""

from __future__ import annotations

import math

import numpy as np

from quadsweep.stl import ast as A
from quadsweep.stl.fold import apply_fn, compare, robust_compare
from quadsweep.stl.signals import TIME_TOL, TraceBatch


def agg(kind: str, values: list):
    """Max/Min (Forall/Exists on robust values) of a window; nan if any value is nan."""
    if any(v != v for v in values):
        return math.nan
    return max(values) if kind in ("max", "exists") else min(values)


def weighted(weight: float, value: float) -> float:
    """``weight * value`` with 0 * inf = 0 (a zero-length remainder weighs nothing)."""
    return 0.0 if weight == 0 else weight * value


class ReferenceEvaluator:
    """Evaluates nodes on one trace of a :class:`TraceBatch`."""

    def __init__(self, batch: TraceBatch, trace: int = 0):
        self.times = [-math.inf] + [float(x) for x in batch.t]
        self.values = {
            name: [batch.default(name)] + [float(x) for x in sig[trace]]
            for name, sig in batch.signals.items()
        }
        self.values[A.TIME_SIGNAL] = list(self.times)
        self.memo: dict = {}

    # -- time windows ---------------------------------------------------------------------
    def in_force(self, time: float) -> int:
        """Index of the sample in force at a time (0: before the trace)."""
        j = 0
        for k, tk in enumerate(self.times):
            if tk <= time + TIME_TOL:
                j = k
        return j

    def window(self, i: int, a: float, b: float) -> tuple[int, int]:
        if i == 0:
            return 0, 0
        return self.in_force(self.times[i] + a), self.in_force(self.times[i] + b)

    def first_true(self, cond: A.Formula, i: int, a: float, b: float) -> int | None:
        lo, hi = self.window(i, a, b)
        for j in range(max(lo, 1), hi + 1):
            if self.boolean(cond, j):
                return j
        return None

    # -- semantics ------------------------------------------------------------------------
    def term(self, node: A.Term, i: int) -> float:
        key = (node, i, "term")
        if key not in self.memo:
            self.memo[key] = self._term(node, i)
        return self.memo[key]

    def _term(self, node: A.Term, i: int) -> float:
        match node:
            case A.Const(value=v):
                return v
            case A.Signal(name=name):
                return self.values[name][i]
            case A.Apply(fn=fn, args=args):
                return float(apply_fn(fn, [np.float64(self.term(x, i)) for x in args]))
            case A.Ite(cond=c, then=t, other=o):
                return self.term(t, i) if self.boolean(c, i) else self.term(o, i)
            case A.AggOn(agg=kind, a=a, b=b, term=x):
                lo, hi = self.window(i, a, b)
                return agg(kind, [self.term(x, j) for j in range(lo, hi + 1)])
            case A.AggUntil(agg=kind, a=a, b=b, default=d, term=x, until=u):
                j = self.first_true(u, i, a, b)
                if j is None:
                    return d
                return agg(kind, [self.term(x, k) for k in range(min(i, j), max(i, j) + 1)])
            case A.TimeUntil(term=x, a=a, b=b, default=d, until=u):
                j = self.first_true(u, i, a, b)
                return d if j is None else self.term(x, j)
        raise AssertionError(f"not a term: {node}")

    def boolean(self, node: A.Formula, i: int) -> bool:
        key = (node, i, "bool")
        if key not in self.memo:
            self.memo[key] = self._boolean(node, i)
        return self.memo[key]

    def _boolean(self, node: A.Formula, i: int) -> bool:
        match node:
            case A.BoolConst(value=v):
                return v
            case A.Compare(op=op, lhs=lhs, rhs=rhs):
                return bool(compare(op, self.term(lhs, i), self.term(rhs, i)))
            case A.Not(arg=x):
                return not self.boolean(x, i)
            case A.And(lhs=lhs, rhs=rhs):
                return self.boolean(lhs, i) and self.boolean(rhs, i)
            case A.Or(lhs=lhs, rhs=rhs):
                return self.boolean(lhs, i) or self.boolean(rhs, i)
            case A.LogicOn(agg=kind, a=a, b=b, arg=x):
                lo, hi = self.window(i, a, b)
                vals = [self.boolean(x, j) for j in range(lo, hi + 1)]
                return all(vals) if kind == "forall" else any(vals)
            case A.LogicUntil(agg=kind, a=a, b=b, default=d, arg=x, until=u):
                j = self.first_true(u, i, a, b)
                if j is None:
                    return d
                vals = [self.boolean(x, k) for k in range(min(i, j), max(i, j) + 1)]
                return all(vals) if kind == "forall" else any(vals)
            case A.SampleUntil(arg=x, a=a, b=b, default=d, until=u):
                j = self.first_true(u, i, a, b)
                return d if j is None else self.boolean(x, j)
            case A.AvgUntil(arg=x, a=a, b=b, until=u):
                j = self.first_true(u, i, a, b)
                return j is not None and all(self.boolean(x, k) for k in range(min(i, j), max(i, j) + 1))
        raise AssertionError(f"not a formula: {node}")

    def robust(self, node: A.Formula, i: int) -> float:
        key = (node, i, "robust")
        if key not in self.memo:
            self.memo[key] = self._robust(node, i)
        return self.memo[key]

    def _robust(self, node: A.Formula, i: int) -> float:
        inf = math.inf
        match node:
            case A.BoolConst(value=v):
                return inf if v else -inf
            case A.Compare(op=op, lhs=lhs, rhs=rhs):
                return float(robust_compare(op, self.term(lhs, i), self.term(rhs, i)))
            case A.Not(arg=x):
                return -self.robust(x, i)
            case A.And(lhs=lhs, rhs=rhs):
                return agg("min", [self.robust(lhs, i), self.robust(rhs, i)])
            case A.Or(lhs=lhs, rhs=rhs):
                return agg("max", [self.robust(lhs, i), self.robust(rhs, i)])
            case A.LogicOn(agg=kind, a=a, b=b, arg=x):
                lo, hi = self.window(i, a, b)
                return agg(kind, [self.robust(x, j) for j in range(lo, hi + 1)])
            case A.LogicUntil(agg=kind, a=a, b=b, default=d, arg=x, until=u):
                j = self.first_true(u, i, a, b)
                if j is None:
                    return inf if d else -inf
                return agg(kind, [self.robust(x, k) for k in range(min(i, j), max(i, j) + 1)])
            case A.SampleUntil(arg=x, a=a, b=b, default=d, until=u):
                j = self.first_true(u, i, a, b)
                if j is None:
                    return inf if d else -inf
                return self.robust(x, j)
            case A.AvgUntil(arg=x, a=a, b=b, until=u):
                j = self.first_true(u, i, a, b)
                if j is None:
                    return -inf
                t = self.times[i]
                weight = max(0.0, (t + b) - max(self.times[j], t + a))
                worst = agg("min", [self.robust(x, k) for k in range(min(i, j), max(i, j) + 1)])
                return weighted(weight, worst)
        raise AssertionError(f"not a formula: {node}")

    def evaluate(self, node: A.Node, robust: bool = False) -> np.ndarray:
        """Values at the trace's samples (bool for formulas unless robust)."""
        n = len(self.times)
        if isinstance(node, A.Term):
            return np.array([self.term(node, i) for i in range(1, n)], dtype=np.float64)
        if robust:
            return np.array([self.robust(node, i) for i in range(1, n)], dtype=np.float64)
        return np.array([self.boolean(node, i) for i in range(1, n)], dtype=bool)


def evaluate_reference(node: A.Node, batch: TraceBatch, robust: bool = False) -> np.ndarray:
    """[n_traces, n] values of a node on every trace of a batch."""
    batch.require(A.signals_of(node))
    return np.stack([ReferenceEvaluator(batch, k).evaluate(node, robust) for k in range(batch.n_traces)])
