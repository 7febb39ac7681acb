"""The fast evaluator agrees with the reference evaluator on random formulas and traces."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from stl_strategies import nodes, traces

from quadsweep.stl.fast import CompiledSpec, Windows, evaluate_fast
from quadsweep.stl.reference import evaluate_reference
from quadsweep.stl.signals import TraceBatch

SETTINGS = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True)


@SETTINGS
@given(node=nodes(), batch=traces(), robust=st.booleans())
def test_fast_equals_reference(node, batch, robust):
    assert same(evaluate_fast(node, batch, robust), evaluate_reference(node, batch, robust))


@SETTINGS
@given(node=nodes(depth=4), batch=traces(uniform=False, max_n=15), robust=st.booleans())
def test_fast_equals_reference_on_deep_formulas_and_nonuniform_traces(node, batch, robust):
    assert same(evaluate_fast(node, batch, robust), evaluate_reference(node, batch, robust))


@settings(max_examples=200, deadline=None)
@given(batch=traces(uniform=True, max_n=40), offset=st.floats(-2, 2))
def test_uniform_window_arithmetic_equals_binary_search(batch, offset):
    fast = Windows(batch.t)
    slow = Windows(batch.t)
    slow.uniform = False
    assert np.array_equal(fast.in_force(offset), slow.in_force(offset))


@settings(max_examples=100, deadline=None)
@given(node=nodes(), batch=traces(uniform=True), robust=st.booleans())
def test_uniform_fast_path_equals_general_path(node, batch, robust):
    import quadsweep.stl.fast as fast

    spec = CompiledSpec({"v": node}, robust)
    quick = spec.evaluate(batch)["v"]
    original = fast.Windows.__init__

    def nonuniform(self, t):
        original(self, t)
        self.uniform = False

    fast.Windows.__init__ = nonuniform
    try:
        slow = spec.evaluate(batch)["v"]
    finally:
        fast.Windows.__init__ = original
    assert same(quick, slow)


@settings(max_examples=60, deadline=None)
@given(a=nodes(), b=nodes(), batch=traces())
def test_shared_subexpressions_give_the_same_values_as_separate_runs(a, b, batch):
    together = CompiledSpec({"a": a, "b": b, "a_and_b": a if a == b else b}).evaluate(batch)
    assert same(together["a"], evaluate_fast(a, batch))
    assert same(together["b"], evaluate_fast(b, batch))


def test_compiled_spec_shares_common_subexpressions():
    from quadsweep.stl import machine
    from quadsweep.stl.parser import parse_formula

    spec = CompiledSpec(
        {"p": parse_formula("On[0,1] Max (x - y) > 0"), "q": parse_formula("On[0,1] Max (x - y)")},
        robust={"p"},
    )
    ops = list(spec.code[:, 0])
    assert ops.count(machine.WINDOW) == 1  # the aggregate is computed once for both exports
    assert ops.count(machine.SUB) == 1
    assert ops.count(machine.SIGNAL) == 2


def test_constant_folding_removes_constant_arithmetic():
    from quadsweep.stl import machine
    from quadsweep.stl.parser import parse_formula

    spec = CompiledSpec({"p": parse_formula("x > (2 * 3 - 1) / 5 + On[0,1] Max 4")})
    assert list(spec.code[:, 0]).count(machine.CONST) == 1
    batch = TraceBatch(np.arange(3.0), {"x": np.array([4.0, 5.0, 6.0])})
    assert list(spec.evaluate(batch)["p"][0]) == [False, False, True]


def test_signed_zeros_are_not_shared_as_one_constant():
    """Found by hypothesis: 0.0 == -0.0 in Python, so a compiler sharing equal subexpressions
    by value once gave 0.5 / -0.0 (-inf) to a spec that divided by +0.0 (+inf)."""
    from quadsweep.stl import ast as A

    zero_neg = A.Ite(A.BoolConst(True), A.Apply("neg", (A.Const(0.0),)), A.Const(0.0))
    a = A.Apply("+", (A.Signal("x"), zero_neg))
    b = A.Apply(
        "/", (A.Const(0.5), A.AggOn("max", -0.3, -0.3, A.Ite(A.BoolConst(True), A.Const(0.0), A.Const(0.5))))
    )
    batch = TraceBatch(np.array([0.0]), {"x": np.zeros((1, 1))}, {"x": -np.inf})
    together = CompiledSpec({"a": a, "b": b}).evaluate(batch)
    assert same(together["b"], evaluate_fast(b, batch))
    assert A.Const(0.0) != A.Const(-0.0) and A.Const(0.0) == A.Const(0.0)
