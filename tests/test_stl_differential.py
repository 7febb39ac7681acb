"""The fast evaluator agrees with the reference evaluator on random formulas and traces."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from stl_strategies import nodes, traces

from stl.fast import CompiledSpec, Windows, evaluate_fast
from stl.reference import evaluate_reference
from stl.signals import TraceBatch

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


@settings(max_examples=60, deadline=None)
@given(a=nodes(), b=nodes(), batch=traces())
def test_shared_subexpressions_give_the_same_values_as_separate_runs(a, b, batch):
    together = CompiledSpec({"a": a, "b": b, "a_and_b": a if a == b else b}).evaluate(batch)
    assert same(together["a"], evaluate_fast(a, batch))
    assert same(together["b"], evaluate_fast(b, batch))


def test_compiled_spec_shares_common_subexpressions():
    from stl.parser import parse_formula

    shared = parse_formula("On[0,1] Max (x - y)")
    spec = CompiledSpec({"p": parse_formula("On[0,1] Max (x - y) > 0"), "q": shared})
    batch = TraceBatch(np.arange(5.0), {"x": np.arange(5.0), "y": np.zeros(5)})
    from stl import fast

    run = fast._Run(batch, robust=False)
    for node in spec.exports.values():
        run.value(node)
    windows = [key for key in run.memo if type(key[0]).__name__ == "AggOn"]
    assert len(windows) == 1  # the aggregate was computed once for both exports
