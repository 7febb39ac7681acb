"""The fast evaluator: compile a spec once into a register-machine program, run it on a
batch of traces with one numba kernel (:mod:`quadsweep.stl.machine`).

Exports are constant-folded and share common sub-expressions (one register per distinct
(node, semantics)); window indices are computed once per (a, b) and time base. Uniformly
sampled traces take van Herk-Gil-Werman window extremes by index arithmetic; any other
time base uses binary-searched window tables and a monotone deque. O(n) per operator
whatever the window length.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping

import numpy as np

from quadsweep.stl import ast as A
from quadsweep.stl import machine as M
from quadsweep.stl.errors import InputError
from quadsweep.stl.fold import fold
from quadsweep.stl.signals import TIME_TOL, TraceBatch

_FUNCTIONS = {
    "+": M.ADD,
    "-": M.SUB,
    "*": M.MUL,
    "/": M.DIV,
    "neg": M.NEG,
    "abs": M.ABS,
    "min": M.MIN,
    "max": M.MAX,
}
_COMPARE = {"<": M.LT, "<=": M.LE, ">": M.GT, ">=": M.GE}


class Windows:
    """Window index tables for one time base: for each sample (and the virtual one), the
    index in force at t + a and at t + b."""

    def __init__(self, t: np.ndarray):
        self.t = t
        self.n = t.size
        steps = np.diff(t)
        self.dt = float(steps[0]) if steps.size else 1.0
        # one sample is trivially uniform
        self.uniform = not steps.size or bool(np.allclose(steps, self.dt, rtol=1e-9, atol=1e-12))

    def offset(self, offset: float) -> int:
        """On a uniform time base: how many samples away t + offset lies (rounded down)."""
        return math.floor((offset + TIME_TOL) / self.dt)

    def in_force(self, offset: float) -> np.ndarray:
        if self.uniform:
            k = np.arange(self.n) + self.offset(offset)
            idx = np.clip(k, -1, self.n - 1) + 1
        else:
            idx = np.searchsorted(self.t, self.t + offset + TIME_TOL, side="right")
        return np.concatenate([[0], idx]).astype(np.int64)


class _Program:
    """Instructions emitted for a set of exports."""

    def __init__(self) -> None:
        self.code: list[tuple[int, int, int, int, int, int]] = []
        self.cargs: list[tuple[float, float]] = []
        self.regs: dict[tuple[A.Node, str], int] = {}
        # (condition, a, b) -> the (index, found) registers of its FIRST scan, shared by every
        # until over the same condition and window.
        self.scans: dict[tuple[A.Formula, float, float], tuple[int, int]] = {}
        self.n_regs = 0
        self.signals: list[str] = []
        self.windows: list[tuple[float, float]] = []

    def new_reg(self) -> int:
        self.n_regs += 1
        return self.n_regs - 1

    def emit(self, op, a1=0, a2=0, a3=0, win=0, c1=0.0, c2=0.0, dst=None) -> int:
        d = self.new_reg() if dst is None else dst
        self.code.append((op, d, a1, a2, a3, win))
        self.cargs.append((float(c1), float(c2)))
        return d

    def window(self, a: float, b: float) -> int:
        if (a, b) not in self.windows:
            self.windows.append((a, b))
        return self.windows.index((a, b))

    def signal(self, name: str) -> int:
        if name not in self.signals:
            self.signals.append(name)
        return self.signals.index(name)

    def value(self, node: A.Node, mode: str) -> int:
        """Register holding a node's value; mode is term, bool or robust."""
        mode = "term" if isinstance(node, A.Term) else mode
        key = (node, mode)
        if key not in self.regs:
            self.regs[key] = {"term": self._term, "bool": self._bool, "robust": self._robust}[mode](node)
        return self.regs[key]

    def first(self, cond: A.Formula, a: float, b: float) -> tuple[int, int]:
        key = (cond, a, b)
        if key not in self.scans:
            c = self.value(cond, "bool")
            found = self.new_reg()
            self.scans[key] = (self.emit(M.FIRST, c, found, 0, self.window(a, b)), found)
        return self.scans[key]

    def _term(self, node: A.Term) -> int:
        match node:
            case A.Const(value=v):
                return self.emit(M.CONST, c1=v)
            case A.Signal(name=name):
                if name == A.TIME_SIGNAL:
                    return self.emit(M.TIME)
                return self.emit(M.SIGNAL, self.signal(name))
            case A.Apply(fn=fn, args=args):
                regs = [self.value(x, "term") for x in args]
                return self.emit(_FUNCTIONS[fn], regs[0], regs[-1])
            case A.Ite(cond=c, then=t, other=o):
                return self.emit(M.ITE, self.value(c, "bool"), self.value(t, "term"), self.value(o, "term"))
            case A.AggOn(agg=kind, a=a, b=b, term=x):
                return self.emit(
                    M.WINDOW, self.value(x, "term"), win=self.window(a, b), c2=float(kind == "max")
                )
            case A.AggUntil(agg=kind, a=a, b=b, default=d, term=x, until=u):
                j, found = self.first(u, a, b)
                return self.emit(M.SPAN, self.value(x, "term"), j, found, c1=d, c2=float(kind == "max"))
            case A.TimeUntil(term=x, a=a, b=b, default=d, until=u):
                j, found = self.first(u, a, b)
                return self.emit(M.TAKE, self.value(x, "term"), j, found, c1=d)
        raise AssertionError(f"not a term: {node}")

    def _bool(self, node: A.Formula) -> int:
        match node:
            case A.BoolConst(value=v):
                return self.emit(M.CONST, c1=float(v))
            case A.Compare(op=op, lhs=lhs, rhs=rhs):
                return self.emit(_COMPARE[op], self.value(lhs, "term"), self.value(rhs, "term"))
            case A.Not(arg=x):
                return self.emit(M.NOT, self.value(x, "bool"))
            case A.And(lhs=lhs, rhs=rhs):
                return self.emit(M.AND, self.value(lhs, "bool"), self.value(rhs, "bool"))
            case A.Or(lhs=lhs, rhs=rhs):
                return self.emit(M.OR, self.value(lhs, "bool"), self.value(rhs, "bool"))
            case A.LogicOn(agg=kind, a=a, b=b, arg=x):
                return self.emit(
                    M.WINDOW, self.value(x, "bool"), win=self.window(a, b), c2=float(kind == "exists")
                )
            case A.LogicUntil(agg=kind, a=a, b=b, default=d, arg=x, until=u):
                j, found = self.first(u, a, b)
                return self.emit(
                    M.SPAN, self.value(x, "bool"), j, found, c1=float(d), c2=float(kind == "exists")
                )
            case A.SampleUntil(arg=x, a=a, b=b, default=d, until=u):
                j, found = self.first(u, a, b)
                return self.emit(M.TAKE, self.value(x, "bool"), j, found, c1=float(d))
            case A.AvgUntil(arg=x, a=a, b=b, until=u):
                j, found = self.first(u, a, b)
                return self.emit(M.SPAN, self.value(x, "bool"), j, found, c1=0.0, c2=0.0)
        raise AssertionError(f"not a formula: {node}")

    def _robust(self, node: A.Formula) -> int:
        inf = math.inf
        match node:
            case A.BoolConst(value=v):
                return self.emit(M.CONST, c1=inf if v else -inf)
            case A.Compare(op=op, lhs=lhs, rhs=rhs):
                sign = 1.0 if op in (">", ">=") else -1.0
                return self.emit(M.MARGIN, self.value(lhs, "term"), self.value(rhs, "term"), c1=sign)
            case A.Not(arg=x):
                return self.emit(M.NEG, self.value(x, "robust"))
            case A.And(lhs=lhs, rhs=rhs):
                return self.emit(M.MIN, self.value(lhs, "robust"), self.value(rhs, "robust"))
            case A.Or(lhs=lhs, rhs=rhs):
                return self.emit(M.MAX, self.value(lhs, "robust"), self.value(rhs, "robust"))
            case A.LogicOn(agg=kind, a=a, b=b, arg=x):
                return self.emit(
                    M.WINDOW, self.value(x, "robust"), win=self.window(a, b), c2=float(kind == "exists")
                )
            case A.LogicUntil(agg=kind, a=a, b=b, default=d, arg=x, until=u):
                j, found = self.first(u, a, b)
                return self.emit(
                    M.SPAN,
                    self.value(x, "robust"),
                    j,
                    found,
                    c1=inf if d else -inf,
                    c2=float(kind == "exists"),
                )
            case A.SampleUntil(arg=x, a=a, b=b, default=d, until=u):
                j, found = self.first(u, a, b)
                return self.emit(M.TAKE, self.value(x, "robust"), j, found, c1=inf if d else -inf)
            case A.AvgUntil(arg=x, a=a, b=b, until=u):
                j, found = self.first(u, a, b)
                worst = self.emit(M.SPAN, self.value(x, "robust"), j, found, c1=-inf, c2=0.0)
                return self.emit(M.AVG_WEIGHT, worst, j, found, c1=a, c2=b)
        raise AssertionError(f"not a formula: {node}")


_READS = {
    M.CONST: (),
    M.SIGNAL: (),
    M.TIME: (),
    M.WINDOW: (2,),
    M.FIRST: (2,),
    M.NEG: (2,),
    M.ABS: (2,),
    M.NOT: (2,),
    M.ITE: (2, 3, 4),
    M.TAKE: (2, 3, 4),
    M.SPAN: (2, 3, 4),
    M.AVG_WEIGHT: (2, 3, 4),
}
_BINARY = (2, 3)


def allocate_registers(code: np.ndarray, outputs: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Map one-value-per-register code onto few registers by liveness, so that a trace's
    working set stays in cache. A destination never shares a register with a source of
    its own instruction (window instructions read other samples than they write)."""
    code = code.copy()
    last_use: dict[int, int] = {}
    for k, ins in enumerate(code):
        for field in _READS.get(int(ins[0]), _BINARY):
            last_use[int(ins[field])] = k
    for reg in outputs:
        last_use[int(reg)] = len(code)
    physical: dict[int, int] = {}
    free: list[int] = []
    n_physical = 0

    def take() -> int:
        nonlocal n_physical
        if free:
            return free.pop()
        n_physical += 1
        return n_physical - 1

    for k, ins in enumerate(code):
        reads = [int(ins[f]) for f in _READS.get(int(ins[0]), _BINARY)]
        writes = [int(ins[1])] + ([int(ins[3])] if ins[0] == M.FIRST else [])
        for f in _READS.get(int(ins[0]), _BINARY):
            ins[f] = physical[int(ins[f])]
        for w, field in zip(writes, (1, 3), strict=False):
            physical[w] = take()
            ins[field] = physical[w]
        for r in set(reads):
            if last_use.get(r) == k:
                free.append(physical[r])
        for w in writes:  # a value nobody reads
            if w not in last_use:
                free.append(physical[w])
    return code, np.array([physical[int(r)] for r in outputs], dtype=np.int64), max(n_physical, 1)


class CompiledSpec:
    """A set of named properties compiled once for batch evaluation.

    ``robust``: True (every formula export robust), False, or the names of the exports to
    evaluate robustly; all exports share one program, so common sub-terms are computed
    once whichever semantics reads them.
    """

    def __init__(self, exports: Mapping[str, A.Node], robust: bool | Collection[str] = False):
        self.exports = {name: fold(node) for name, node in exports.items()}
        names = set(self.exports) if robust is True else set(robust or ())
        unknown = names - set(self.exports)
        if unknown:
            raise InputError(f"robust: unknown export(s) {', '.join(sorted(unknown))}")
        self.robust_names = frozenset(names)
        prog = _Program()
        self.out_regs = np.array(
            [prog.value(node, "robust" if name in names else "bool") for name, node in self.exports.items()],
            dtype=np.int64,
        )
        self.is_bool = [isinstance(n, A.Formula) and k not in names for k, n in self.exports.items()]
        self.program = prog
        code = np.array(prog.code, dtype=np.int64).reshape(-1, 6)
        self.code, self.out_regs, self.n_regs = allocate_registers(code, self.out_regs)
        self.cargs = np.array(prog.cargs, dtype=np.float64).reshape(-1, 2)
        self.signals = set(prog.signals)

    def evaluate(self, batch: TraceBatch) -> dict[str, np.ndarray]:
        """[n_traces, n] per export: float for terms and robust formulas, bool otherwise."""
        batch.require(self.signals)
        n = batch.t.size
        win = Windows(batch.t)
        wins = self.program.windows or [(0.0, 0.0)]
        lo_tab = np.stack([win.in_force(a) for a, _ in wins])
        hi_tab = np.stack([win.in_force(b) for _, b in wins])
        if win.uniform:
            offsets = np.array([(win.offset(a), win.offset(b)) for a, b in wins], dtype=np.int64)
            widths = offsets[:, 1] - offsets[:, 0] + 1
            vhgw_len = int(max(M.vhgw_padded_length(n + 1, w) for w in widths))  # + the virtual sample
        else:
            offsets = np.zeros((len(wins), 2), dtype=np.int64)
            vhgw_len = 1
        names = self.program.signals
        signals = np.empty((len(names), batch.n_traces, n))
        for i, name in enumerate(names):
            signals[i] = batch.signals[name]
        defaults = np.array([batch.default(name) for name in names], dtype=np.float64)
        ext_t = np.concatenate([[-math.inf], batch.t])
        out = np.empty((len(self.exports), batch.n_traces, n))
        M.run_program(
            self.code,
            self.cargs,
            signals.reshape(len(names), batch.n_traces, n),
            defaults,
            ext_t,
            win.uniform,
            offsets,
            lo_tab,
            hi_tab,
            self.n_regs,
            vhgw_len,
            self.out_regs,
            out,
        )
        return {name: (out[e] != 0.0) if self.is_bool[e] else out[e] for e, name in enumerate(self.exports)}


def evaluate_fast(node: A.Node, batch: TraceBatch, robust: bool = False) -> np.ndarray:
    """[n_traces, n] values of one node (compiles a one-export spec)."""
    return CompiledSpec({"value": node}, robust).evaluate(batch)["value"]
