"""Constant folding over the AST, with the same IEEE arithmetic as the evaluators."""

from __future__ import annotations

import numpy as np

from quadsweep.stl.ast import (
    AggOn,
    AggUntil,
    And,
    Apply,
    AvgUntil,
    BoolConst,
    Compare,
    Const,
    Ite,
    LogicOn,
    LogicUntil,
    Node,
    Not,
    Or,
    SampleUntil,
    TimeUntil,
)


def apply_fn(fn: str, args):
    """A pointwise function on floats or arrays, IEEE-754 (x/0 is +-inf, 0/0 is nan)."""
    with np.errstate(all="ignore"):
        match fn:
            case "+":
                return np.add(*args)
            case "-":
                return np.subtract(*args)
            case "*":
                return np.multiply(*args)
            case "/":
                return np.divide(*args)
            case "neg":
                return np.negative(args[0])
            case "abs":
                return np.abs(args[0])
            case "min":
                return np.minimum(*args)
            case "max":
                return np.maximum(*args)
    raise AssertionError(f"unknown function {fn}")


def compare(op: str, lhs, rhs):
    match op:
        case "<":
            return np.less(lhs, rhs)
        case "<=":
            return np.less_equal(lhs, rhs)
        case ">":
            return np.greater(lhs, rhs)
        case ">=":
            return np.greater_equal(lhs, rhs)
    raise AssertionError(f"unknown comparison {op}")


def robust_compare(op: str, lhs, rhs):
    """Robust value of a comparison: the signed margin (``lhs - rhs`` for > and >=).

    Equal operands have margin 0, infinite ones included (where ``inf - inf`` is nan)."""
    with np.errstate(all="ignore"):
        margin = np.subtract(lhs, rhs) if op in (">", ">=") else np.subtract(rhs, lhs)
        return np.where(np.equal(lhs, rhs), 0.0, margin)


def fold(node: Node) -> Node:
    """The node with every constant sub-expression replaced by its value."""
    match node:
        case Apply(fn=fn, args=args):
            args = tuple(fold(a) for a in args)
            if all(isinstance(a, Const) for a in args):
                return Const(float(apply_fn(fn, [a.value for a in args])))
            return Apply(fn, args)
        case Ite(cond=c, then=t, other=o):
            c, t, o = fold(c), fold(t), fold(o)
            if isinstance(c, BoolConst):
                return t if c.value else o
            return t if t == o else Ite(c, t, o)
        case Compare(op=op, lhs=lhs, rhs=rhs):
            return Compare(op, fold(lhs), fold(rhs))
        case Not(arg=x):
            x = fold(x)
            if isinstance(x, Not):
                return x.arg
            return Not(x)
        case And(lhs=lhs, rhs=rhs):
            return And(fold(lhs), fold(rhs))
        case Or(lhs=lhs, rhs=rhs):
            return Or(fold(lhs), fold(rhs))
        case AggOn(agg=agg, a=a, b=b, term=t):
            t = fold(t)
            return t if isinstance(t, Const) else AggOn(agg, a, b, t)
        case AggUntil(agg=agg, a=a, b=b, default=d, term=t, until=u):
            return AggUntil(agg, a, b, d, fold(t), fold(u))
        case TimeUntil(term=t, a=a, b=b, default=d, until=u):
            return TimeUntil(fold(t), a, b, d, fold(u))
        case LogicOn(agg=agg, a=a, b=b, arg=x):
            return LogicOn(agg, a, b, fold(x))
        case LogicUntil(agg=agg, a=a, b=b, default=d, arg=x, until=u):
            return LogicUntil(agg, a, b, d, fold(x), fold(u))
        case SampleUntil(arg=x, a=a, b=b, default=d, until=u):
            return SampleUntil(fold(x), a, b, d, fold(u))
        case AvgUntil(arg=x, a=a, b=b, until=u):
            return AvgUntil(fold(x), a, b, fold(u))
    return node
