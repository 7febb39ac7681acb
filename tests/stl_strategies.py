"""Hypothesis strategies for random STL nodes and random traces (uniform and not)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st

from quadsweep.stl import ast as A
from quadsweep.stl.signals import TraceBatch

offsets = st.sampled_from([-0.3, -0.1, 0.0, 0.05, 0.1, 0.2, 0.25, 0.5, 1.0]) | st.floats(-1, 1)


@st.composite
def windows(draw):
    a, b = draw(offsets), draw(offsets)
    return (a, b) if a <= b else (b, a)


leaf_terms = st.one_of(
    st.sampled_from([0.0, 0.5, -1.0, 2.0, math.inf, -math.inf]).map(A.Const),
    st.sampled_from(["x", "y", "t"]).map(A.Signal),
)


def extend(children):
    terms, formulas = children
    return st.one_of(
        st.tuples(st.sampled_from(["+", "-", "*", "/", "min", "max"]), terms, terms).map(
            lambda v: A.Apply(v[0], (v[1], v[2]))
        ),
        st.tuples(st.sampled_from(["neg", "abs"]), terms).map(lambda v: A.Apply(v[0], (v[1],))),
    )


@st.composite
def nodes(draw, depth: int = 3, want: str = "any"):
    """A random term (want='term'), formula (want='formula') or either."""
    kind = want if want != "any" else draw(st.sampled_from(["term", "formula"]))
    if depth <= 0:
        if kind == "term":
            return draw(leaf_terms)
        lhs, rhs = draw(leaf_terms), draw(leaf_terms)
        return A.Compare(draw(st.sampled_from(A.COMPARISONS)), lhs, rhs)
    sub_t = nodes(depth - 1, "term")
    sub_f = nodes(depth - 1, "formula")
    if kind == "term":
        choice = draw(st.integers(0, 6))
        a, b = draw(windows())
        d = draw(st.sampled_from([0.0, -1.0, math.inf]))
        agg = draw(st.sampled_from(["max", "min"]))
        match choice:
            case 0:
                return draw(leaf_terms)
            case 1:
                fn = draw(st.sampled_from(["+", "-", "*", "/", "min", "max"]))
                return A.Apply(fn, (draw(sub_t), draw(sub_t)))
            case 2:
                return A.Apply(draw(st.sampled_from(["neg", "abs"])), (draw(sub_t),))
            case 3:
                return A.Ite(draw(sub_f), draw(sub_t), draw(sub_t))
            case 4:
                return A.AggOn(agg, a, b, draw(sub_t))
            case 5:
                return A.AggUntil(agg, a, b, d, draw(sub_t), draw(sub_f))
            case _:
                return A.TimeUntil(draw(sub_t), a, b, d, draw(sub_f))
    choice = draw(st.integers(0, 8))
    a, b = draw(windows())
    dflt = draw(st.booleans())
    match choice:
        case 0:
            return A.BoolConst(draw(st.booleans()))
        case 1:
            return A.Compare(draw(st.sampled_from(A.COMPARISONS)), draw(sub_t), draw(sub_t))
        case 2:
            return A.Not(draw(sub_f))
        case 3:
            return A.And(draw(sub_f), draw(sub_f))
        case 4:
            return A.Or(draw(sub_f), draw(sub_f))
        case 5:
            return A.LogicOn(draw(st.sampled_from(["forall", "exists"])), a, b, draw(sub_f))
        case 6:
            agg = draw(st.sampled_from(["forall", "exists"]))
            return A.LogicUntil(agg, a, b, dflt, draw(sub_f), draw(sub_f))
        case 7:
            return A.SampleUntil(draw(sub_f), a, b, dflt, draw(sub_f))
        case _:
            return A.AvgUntil(draw(sub_f), a, b, draw(sub_f))


@st.composite
def traces(draw, uniform: bool | None = None, max_n: int = 25):
    n = draw(st.integers(1, max_n))
    is_uniform = draw(st.booleans()) if uniform is None else uniform
    if is_uniform:
        dt = draw(st.sampled_from([0.01, 0.03, 0.05, 0.1, 0.25]))
        t = draw(st.sampled_from([0.0, 1.0, -0.5])) + dt * np.arange(n)
    else:
        gaps = draw(st.lists(st.floats(0.01, 0.4), min_size=n, max_size=n))
        t = np.cumsum(gaps) - gaps[0]
    values = st.floats(-2, 2, allow_nan=False) | st.sampled_from([0.0, 0.5, -1.0])
    n_traces = draw(st.integers(1, 3))
    sig = {
        name: np.array(draw(st.lists(values, min_size=n * n_traces, max_size=n * n_traces))).reshape(
            n_traces, n
        )
        for name in ("x", "y")
    }
    defaults = {name: draw(st.sampled_from([-math.inf, 0.0, 1.5, math.inf])) for name in ("x", "y")}
    return TraceBatch(t, sig, defaults)
