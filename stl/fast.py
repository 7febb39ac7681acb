"""The fast evaluator: compile a spec once, evaluate it on a batch of traces.

Every node becomes an array [n_traces, n + 1] (column 0 is the virtual sample before the
trace, as in :mod:`stl.reference`). Per operator the work is O(n) whatever the window:
monotone-deque sliding max/min (numba) for numeric and robust aggregates, prefix counts
for Boolean Forall/Exists, a backward scan (reverse cumulative minimum) for the first
instant where an until condition holds. Exports are constant-folded and share common
sub-expressions; window indices are computed once per (a, b). Uniformly sampled traces
get window indices by arithmetic, others by binary search.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from numba import njit

from stl import ast as A
from stl.fold import apply_fn, compare, fold, robust_compare
from stl.parser import TIME_SIGNAL
from stl.signals import TIME_TOL, TraceBatch


@njit(cache=True)
def sliding_extreme(x, lo, hi, is_max, out):
    """out[k, i] = max (or min) of x[k, lo[k, i] .. hi[k, i]]; nan wins. lo, hi must be
    non-decreasing in i with lo <= hi. O(n) per trace (monotone deque)."""
    n_traces, n = x.shape
    dq = np.empty(n, dtype=np.int64)
    for k in range(n_traces):
        head, tail, nxt = 0, 0, 0
        for i in range(n):
            while nxt <= hi[k, i]:
                v = x[k, nxt]
                while tail > head:
                    w = x[k, dq[tail - 1]]
                    if math.isnan(v) or (not math.isnan(w) and (v >= w if is_max else v <= w)):
                        tail -= 1
                    else:
                        break
                dq[tail] = nxt
                tail += 1
                nxt += 1
            while dq[head] < lo[k, i]:
                head += 1
            out[k, i] = x[k, dq[head]]


class Windows:
    """Window index arrays for one trace time base, cached per (a, b)."""

    def __init__(self, t: np.ndarray):
        self.t = t
        self.n = t.size
        self.ext_t = np.concatenate([[-math.inf], t])
        steps = np.diff(t)
        self.dt = float(steps[0]) if steps.size else 0.0
        self.uniform = bool(steps.size) and bool(np.allclose(steps, self.dt, rtol=1e-9, atol=1e-12))
        self.cache: dict[tuple[float, float], tuple[np.ndarray, np.ndarray]] = {}

    def in_force(self, offset: float) -> np.ndarray:
        """For each sample (and the virtual one), the index in force at t + offset."""
        if self.uniform:
            k = np.arange(self.n) + math.floor((offset + TIME_TOL) / self.dt)
            idx = np.clip(k, -1, self.n - 1) + 1
        else:
            idx = np.searchsorted(self.t, self.t + offset + TIME_TOL, side="right")
        return np.concatenate([[0], idx]).astype(np.int64)

    def __call__(self, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
        key = (a, b)
        if key not in self.cache:
            self.cache[key] = (self.in_force(a), self.in_force(b))
        return self.cache[key]


def _window_extreme(x: np.ndarray, lo: np.ndarray, hi: np.ndarray, kind: str) -> np.ndarray:
    out = np.empty_like(x)
    lo2 = np.broadcast_to(lo, x.shape) if lo.ndim == 1 else lo
    hi2 = np.broadcast_to(hi, x.shape) if hi.ndim == 1 else hi
    sliding_extreme(x, lo2, hi2, kind in ("max", "exists"), out)
    return out


def _window_bool(x: np.ndarray, lo: np.ndarray, hi: np.ndarray, kind: str) -> np.ndarray:
    """Forall/Exists of a Boolean array over windows, by prefix counts of trues."""
    counts = np.zeros((x.shape[0], x.shape[1] + 1), dtype=np.int64)
    np.cumsum(x, axis=1, out=counts[:, 1:])
    lo2 = np.broadcast_to(lo, x.shape)
    hi2 = np.broadcast_to(hi, x.shape)
    trues = np.take_along_axis(counts, hi2 + 1, axis=1) - np.take_along_axis(counts, lo2, axis=1)
    return trues == (hi2 - lo2 + 1) if kind == "forall" else trues > 0


class CompiledSpec:
    """A set of named properties compiled for batch evaluation."""

    def __init__(self, exports: Mapping[str, A.Node], robust: bool = False):
        self.robust = robust
        self.exports = {name: fold(node) for name, node in exports.items()}
        self.signals = set().union(*(A.signals_of(n) for n in self.exports.values())) - {
            TIME_SIGNAL
        }

    def evaluate(self, batch: TraceBatch) -> dict[str, np.ndarray]:
        """[n_traces, n] per export: float for terms and robust formulas, bool otherwise."""
        batch.require(self.signals)
        run = _Run(batch, self.robust)
        with np.errstate(all="ignore"):
            return {name: run.value(node)[:, 1:] for name, node in self.exports.items()}


class _Run:
    """One evaluation: the node values of a batch, memoised (common sub-expressions)."""

    def __init__(self, batch: TraceBatch, robust: bool):
        self.batch = batch
        self.robust = robust
        self.windows = Windows(batch.t)
        self.shape = (batch.n_traces, batch.t.size + 1)
        self.memo: dict[tuple[A.Node, str], np.ndarray] = {}
        self.arange = np.arange(self.shape[1])

    def value(self, node: A.Node) -> np.ndarray:
        if isinstance(node, A.Term):
            return self.term(node)
        return self.rob(node) if self.robust else self.boolean(node)

    def _memo(self, node, mode, fn):
        key = (node, mode)
        if key not in self.memo:
            self.memo[key] = fn(node)
        return self.memo[key]

    def first_true(self, cond: A.Formula, a: float, b: float):
        """(index, found): per sample the first real sample of L..R where cond holds."""
        c = self.boolean(cond)
        lo, hi = self.windows(a, b)
        big = self.shape[1]
        idx = np.where(c, self.arange, big)
        nxt = np.minimum.accumulate(idx[:, ::-1], axis=1)[:, ::-1]
        j = nxt[:, np.maximum(lo, 1)]
        found = j <= hi
        found[:, 0] = False
        return np.minimum(j, big - 1), found

    def span(self, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Index bounds of [t, t'] (either order) per trace and sample."""
        return np.minimum(self.arange, j), np.maximum(self.arange, j)

    # -- terms --------------------------------------------------------------------------
    def term(self, node: A.Term) -> np.ndarray:
        return self._memo(node, "term", self._term)

    def _term(self, node: A.Term) -> np.ndarray:
        match node:
            case A.Const(value=v):
                return np.full(self.shape, v)
            case A.Signal(name=name):
                out = np.empty(self.shape)
                if name == TIME_SIGNAL:
                    out[:] = self.windows.ext_t
                else:
                    out[:, 0] = self.batch.default(name)
                    out[:, 1:] = self.batch.signals[name]
                return out
            case A.Apply(fn=fn, args=args):
                return np.asarray(apply_fn(fn, [self.term(x) for x in args]), dtype=np.float64)
            case A.Ite(cond=c, then=t, other=o):
                return np.where(self.boolean(c), self.term(t), self.term(o))
            case A.AggOn(agg=kind, a=a, b=b, term=x):
                lo, hi = self.windows(a, b)
                return _window_extreme(self.term(x), lo, hi, kind)
            case A.AggUntil(agg=kind, a=a, b=b, default=d, term=x, until=u):
                j, found = self.first_true(u, a, b)
                lo, hi = self.span(j)
                return np.where(found, _window_extreme(self.term(x), lo, hi, kind), d)
            case A.TimeUntil(term=x, a=a, b=b, default=d, until=u):
                j, found = self.first_true(u, a, b)
                return np.where(found, np.take_along_axis(self.term(x), j, axis=1), d)
        raise AssertionError(f"not a term: {node}")

    # -- Boolean semantics ----------------------------------------------------------------
    def boolean(self, node: A.Formula) -> np.ndarray:
        return self._memo(node, "bool", self._boolean)

    def _boolean(self, node: A.Formula) -> np.ndarray:
        match node:
            case A.BoolConst(value=v):
                return np.full(self.shape, v)
            case A.Compare(op=op, lhs=lhs, rhs=rhs):
                return compare(op, self.term(lhs), self.term(rhs))
            case A.Not(arg=x):
                return ~self.boolean(x)
            case A.And(lhs=lhs, rhs=rhs):
                return self.boolean(lhs) & self.boolean(rhs)
            case A.Or(lhs=lhs, rhs=rhs):
                return self.boolean(lhs) | self.boolean(rhs)
            case A.LogicOn(agg=kind, a=a, b=b, arg=x):
                lo, hi = self.windows(a, b)
                return _window_bool(self.boolean(x), lo, hi, kind)
            case A.LogicUntil(agg=kind, a=a, b=b, default=d, arg=x, until=u):
                j, found = self.first_true(u, a, b)
                lo, hi = self.span(j)
                return np.where(found, _window_bool(self.boolean(x), lo, hi, kind), d)
            case A.SampleUntil(arg=x, a=a, b=b, default=d, until=u):
                j, found = self.first_true(u, a, b)
                return np.where(found, np.take_along_axis(self.boolean(x), j, axis=1), d)
            case A.AvgUntil(arg=x, a=a, b=b, until=u):
                j, found = self.first_true(u, a, b)
                lo, hi = self.span(j)
                return found & _window_bool(self.boolean(x), lo, hi, "forall")
        raise AssertionError(f"not a formula: {node}")

    # -- robust semantics -----------------------------------------------------------------
    def rob(self, node: A.Formula) -> np.ndarray:
        return self._memo(node, "robust", self._rob)

    def _rob(self, node: A.Formula) -> np.ndarray:
        inf = math.inf
        match node:
            case A.BoolConst(value=v):
                return np.full(self.shape, inf if v else -inf)
            case A.Compare(op=op, lhs=lhs, rhs=rhs):
                return robust_compare(op, self.term(lhs), self.term(rhs))
            case A.Not(arg=x):
                return -self.rob(x)
            case A.And(lhs=lhs, rhs=rhs):
                return np.minimum(self.rob(lhs), self.rob(rhs))
            case A.Or(lhs=lhs, rhs=rhs):
                return np.maximum(self.rob(lhs), self.rob(rhs))
            case A.LogicOn(agg=kind, a=a, b=b, arg=x):
                lo, hi = self.windows(a, b)
                return _window_extreme(self.rob(x), lo, hi, kind)
            case A.LogicUntil(agg=kind, a=a, b=b, default=d, arg=x, until=u):
                j, found = self.first_true(u, a, b)
                lo, hi = self.span(j)
                return np.where(
                    found, _window_extreme(self.rob(x), lo, hi, kind), inf if d else -inf
                )
            case A.SampleUntil(arg=x, a=a, b=b, default=d, until=u):
                j, found = self.first_true(u, a, b)
                return np.where(
                    found, np.take_along_axis(self.rob(x), j, axis=1), inf if d else -inf
                )
            case A.AvgUntil(arg=x, a=a, b=b, until=u):
                j, found = self.first_true(u, a, b)
                lo, hi = self.span(j)
                worst = _window_extreme(self.rob(x), lo, hi, "min")
                t = self.windows.ext_t
                weight = np.maximum(0.0, (t + b) - np.maximum(t[j], t + a))
                weighted = np.where(weight == 0, 0.0, weight * worst)
                return np.where(found, weighted, -inf)
        raise AssertionError(f"not a formula: {node}")


def evaluate_fast(node: A.Node, batch: TraceBatch, robust: bool = False) -> np.ndarray:
    """[n_traces, n] values of one node (compiles a one-export spec)."""
    return CompiledSpec({"value": node}, robust).evaluate(batch)["value"]
