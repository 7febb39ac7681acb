"""Abstract syntax of robust STL with aggregates, as frozen hashable dataclasses.

Terms denote real-valued signals, formulas Boolean ones (or, under the robust semantics,
real-valued margins). The derived operators of the paper (Lookup, G, F, STL's U) are built
from these core nodes by the constructors at the end of this module. Each semantics is a
separate evaluator over this tree (:mod:`quadsweep.stl.reference`, :mod:`quadsweep.stl.fast`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

NumAgg = Literal["max", "min"]
BoolAgg = Literal["forall", "exists"]
TIME_SIGNAL = "t"  # the time itself, a signal every trace has (syntax and semantics both use it)
FUNCTIONS = {"+": 2, "-": 2, "*": 2, "/": 2, "neg": 1, "abs": 1, "min": 2, "max": 2}
COMPARISONS = ("<", "<=", ">", ">=")


class Node:
    """Base of terms and formulas."""

    __slots__ = ()


class Term(Node):
    __slots__ = ()


class Formula(Node):
    __slots__ = ()


@dataclass(frozen=True, eq=False)
class Const(Term):
    """A number. Equal (and hashed alike) only to a Const of the same IEEE value, sign of zero
    included: 0.0 == -0.0 in Python, but 1 / 0.0 and 1 / -0.0 differ, so a compiler that
    shares equal subexpressions must not take one for the other."""

    value: float

    def _key(self) -> tuple[float, float]:
        return (self.value, math.copysign(1.0, self.value))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Const) and self._key() == other._key()

    def __hash__(self) -> int:
        return hash((Const, *self._key()))


@dataclass(frozen=True)
class Signal(Term):
    name: str


@dataclass(frozen=True)
class Apply(Term):
    """A pointwise function: one of :data:`FUNCTIONS`."""

    fn: str
    args: tuple[Term, ...]


@dataclass(frozen=True)
class Ite(Term):
    cond: Formula
    then: Term
    other: Term


@dataclass(frozen=True)
class AggOn(Term):
    """``On[a,b] Max e`` / ``On[a,b] Min e``: the aggregate over the window [t+a, t+b]."""

    agg: NumAgg
    a: float
    b: float
    term: Term


@dataclass(frozen=True)
class AggUntil(Term):
    """``(Max e) U{d}[a,b] f``: the aggregate over [t, t'], t' the first instant of
    [t+a, t+b] where f holds; d if there is none."""

    agg: NumAgg
    a: float
    b: float
    default: float
    term: Term
    until: Formula


@dataclass(frozen=True)
class TimeUntil(Term):
    """``e U{d}[a,b] f``: the value of e at t', the first instant of [t+a, t+b] where f holds."""

    term: Term
    a: float
    b: float
    default: float
    until: Formula


@dataclass(frozen=True)
class BoolConst(Formula):
    value: bool


@dataclass(frozen=True)
class Compare(Formula):
    op: str  # one of COMPARISONS
    lhs: Term
    rhs: Term


@dataclass(frozen=True)
class Not(Formula):
    arg: Formula


@dataclass(frozen=True)
class And(Formula):
    lhs: Formula
    rhs: Formula


@dataclass(frozen=True)
class Or(Formula):
    lhs: Formula
    rhs: Formula


@dataclass(frozen=True)
class LogicOn(Formula):
    """``On[a,b] Forall f`` / ``On[a,b] Exists f`` (G and F)."""

    agg: BoolAgg
    a: float
    b: float
    arg: Formula


@dataclass(frozen=True)
class LogicUntil(Formula):
    """``(Forall f) U{d}[a,b] g``: the logic aggregate over [t, t']; STL's U is Forall, d = false."""

    agg: BoolAgg
    a: float
    b: float
    default: bool
    arg: Formula
    until: Formula


@dataclass(frozen=True)
class SampleUntil(Formula):
    """``f U{d}[a,b] g``: the value of f at t', the first instant of [t+a, t+b] where g holds."""

    arg: Formula
    a: float
    b: float
    default: bool
    until: Formula


@dataclass(frozen=True)
class AvgUntil(Formula):
    """``f Uavg[a,b] g``: STL's until in the standard semantics; its robust value is
    ``(t + b - t') * min robustness of f over [t, t']``, -inf if g never holds."""

    arg: Formula
    a: float
    b: float
    until: Formula


def implies(lhs: Formula, rhs: Formula) -> Formula:
    return Or(Not(lhs), rhs)


def globally(a: float, b: float, f: Formula) -> Formula:
    return LogicOn("forall", a, b, f)


def eventually(a: float, b: float, f: Formula) -> Formula:
    return LogicOn("exists", a, b, f)


def until(a: float, b: float, f: Formula, g: Formula) -> Formula:
    return LogicUntil("forall", a, b, False, f, g)


def lookup(a: float, default: float | bool, x: Node) -> Node:
    """``Lookup[a](d) x``: x at t+a (the value in force there), d if t+a precedes the trace."""
    if isinstance(x, Formula):
        return SampleUntil(x, a, a, bool(default), BoolConst(True))
    return TimeUntil(x, a, a, float(default), BoolConst(True))


def children(node: Node) -> tuple[Node, ...]:
    """The direct sub-terms and sub-formulas of a node."""
    match node:
        case Apply(args=args):
            return args
        case Ite(cond=c, then=t, other=o):
            return (c, t, o)
        case AggOn(term=t):
            return (t,)
        case AggUntil(term=t, until=u) | TimeUntil(term=t, until=u):
            return (t, u)
        case Compare(lhs=lhs, rhs=rhs) | And(lhs=lhs, rhs=rhs) | Or(lhs=lhs, rhs=rhs):
            return (lhs, rhs)
        case Not(arg=x) | LogicOn(arg=x):
            return (x,)
        case LogicUntil(arg=x, until=u) | SampleUntil(arg=x, until=u) | AvgUntil(arg=x, until=u):
            return (x, u)
    return ()


def signals_of(node: Node) -> set[str]:
    """Names of the signals a node reads."""
    if isinstance(node, Signal):
        return {node.name}
    out: set[str] = set()
    for child in children(node):
        out |= signals_of(child)
    return out
