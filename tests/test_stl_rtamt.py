"""Cross-check against RTAMT on the fragment both share: G, F, Boolean operators and
arithmetic on discrete traces (unit time steps), robust semantics.

RTAMT drops samples past the end of the trace where we hold the last value, so values
are compared only where every window lies inside the trace."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from quadsweep.stl.fast import evaluate_fast
from quadsweep.stl.parser import parse_formula
from quadsweep.stl.signals import TraceBatch

rtamt = pytest.importorskip("rtamt")


@st.composite
def terms(draw, depth=2):
    """(our text, RTAMT text) of a term."""
    if depth == 0 or draw(st.booleans()):
        leaf = draw(st.sampled_from(["x", "y", "1.5", "0.5", "2"]))
        return leaf, leaf
    a, b = draw(terms(depth - 1)), draw(terms(depth - 1))
    op = draw(st.sampled_from(["+", "-", "*", "abs"]))
    if op == "abs":
        return f"abs({a[0]})", f"abs({a[1]})"
    return f"({a[0]} {op} {b[0]})", f"({a[1]} {op} {b[1]})"


@st.composite
def formulas(draw, depth=3):
    """(our text, RTAMT text, horizon: how far ahead the formula looks)."""
    kind = draw(st.sampled_from(["cmp", "not", "and", "or", "G", "F"]) if depth else st.just("cmp"))
    if kind == "cmp":
        a, b = draw(terms()), draw(terms())
        op = draw(st.sampled_from(["<", "<=", ">", ">="]))
        return f"({a[0]} {op} {b[0]})", f"({a[1]} {op} {b[1]})", 0
    f = draw(formulas(depth - 1))
    if kind == "not":
        return f"!{f[0]}", f"not({f[1]})", f[2]
    if kind in ("and", "or"):
        g = draw(formulas(depth - 1))
        ours, theirs = ("&", "and") if kind == "and" else ("|", "or")
        return f"({f[0]} {ours} {g[0]})", f"({f[1]} {theirs} {g[1]})", max(f[2], g[2])
    a = draw(st.integers(0, 3))
    b = a + draw(st.integers(0, 3))
    word = "always" if kind == "G" else "eventually"
    return f"{kind}[{a},{b}]({f[0]})", f"{word}[{a},{b}]({f[1]})", f[2] + b


def rtamt_robustness(text: str, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    spec = rtamt.StlDiscreteTimeSpecification()
    for name in ("x", "y", "out"):
        spec.declare_var(name, "float")
    spec.spec = f"out = {text}"
    spec.parse()
    result = spec.evaluate({"time": list(range(len(x))), "x": list(x), "y": list(y)})
    return np.array([v for _, v in result], dtype=float)


values = st.lists(st.integers(-4, 4).map(lambda v: v / 2), min_size=12, max_size=12)


@settings(max_examples=80, deadline=None)
@given(f=formulas(), x=values, y=values)
@example(  # a horizon (13) longer than the trace (12): no sample to compare, not the last 11
    f=("G[3,6](G[3,6](G[0,1]((x + x) < x)))", "always[3,6](always[3,6](always[0,1]((x + x) < x)))", 13),
    x=[0.0] * 12,
    y=[0.0] * 12,
)
def test_robustness_agrees_with_rtamt(f, x, y):
    ours_text, rtamt_text, horizon = f
    x, y = np.array(x), np.array(y)
    batch = TraceBatch(np.arange(len(x), dtype=float), {"x": x, "y": y})
    ours = evaluate_fast(parse_formula(ours_text), batch, robust=True)[0]
    theirs = rtamt_robustness(rtamt_text, x, y)
    # The samples whose whole window lies inside the trace (none when the formula's horizon
    # is longer than the trace: a negative count would slice from the end instead).
    inside = max(0, len(x) - horizon)
    np.testing.assert_allclose(ours[:inside], theirs[:inside], rtol=1e-12, atol=1e-12)


def test_a_known_case():
    x, y = np.array([1, 3, 2, 5, 4, 1.0]), np.array([0, 1, 0, 1, 5, 2.0])
    batch = TraceBatch(np.arange(6.0), {"x": x, "y": y})
    ours = evaluate_fast(parse_formula("G[0,2](x > 1.5) & F[1,3](y - x < 0.5)"), batch, True)[0]
    theirs = rtamt_robustness("always[0,2](x > 1.5) and eventually[1,3](y - x < 0.5)", x, y)
    assert ours[:3].tolist() == theirs[:3].tolist() == [-0.5, 0.5, 0.5]
