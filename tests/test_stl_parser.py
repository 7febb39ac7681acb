"""The parser: surface syntax, definitions and exports, and located error messages."""

from __future__ import annotations

import pytest

from quadsweep.stl import ast as A
from quadsweep.stl.parser import SpecError, parse_formula, parse_spec

x, y = A.Signal("x"), A.Signal("y")


def test_required_surface_syntax():
    assert parse_formula("G[0,1](x > 0)") == A.globally(0, 1, A.Compare(">", x, A.Const(0)))
    assert parse_formula("F[0.5,2](x <= 1.5)") == A.eventually(0.5, 2, A.Compare("<=", x, A.Const(1.5)))
    assert parse_formula("(x > 0) U[0,1] (y >= 0)") == A.until(
        0, 1, A.Compare(">", x, A.Const(0)), A.Compare(">=", y, A.Const(0))
    )
    assert parse_formula("On[-1,2] Max x") == A.AggOn("max", -1, 2, x)
    assert parse_formula("On[0,2] Min abs(x)") == A.AggOn("min", 0, 2, A.Apply("abs", (x,)))
    assert parse_formula("Lookup[-0.01](0) x") == A.lookup(-0.01, 0.0, x)
    f = parse_formula("!(x < 1) & (y > 2) | (x > 3)")
    assert isinstance(f, A.Or) and isinstance(f.lhs, A.And) and isinstance(f.lhs.lhs, A.Not)
    assert parse_formula("x - 2 * y / 4") == A.Apply(
        "-", (x, A.Apply("/", (A.Apply("*", (A.Const(2), y)), A.Const(4))))
    )


def test_definitions_parameters_and_exports():
    spec = parse_spec(
        """
        # a comment
        param d = 0.05
        signal x, q
        def stable(s, a, b) = (On[a,b] Max s) - (On[a,b] Min s) < d
        def twice(v) = 2 * v
        export calm = stable(q, 0, twice(0.25))
        export level = On[0, 1] Max x
        """,
        params={"d": 0.1},
    )
    assert spec.params == {"d": 0.1}
    assert spec.signals == ("x", "q")
    q = A.Signal("q")
    assert spec.exports["calm"] == A.Compare(
        "<", A.Apply("-", (A.AggOn("max", 0, 0.5, q), A.AggOn("min", 0, 0.5, q))), A.Const(0.1)
    )
    assert isinstance(spec.exports["level"], A.AggOn)
    assert hash(spec.exports["calm"]) == hash(parse_spec(spec.source, {"d": 0.1}).exports["calm"])


def error_of(fn, *args, **kwargs) -> str:
    with pytest.raises(SpecError) as info:
        fn(*args, **kwargs)
    return str(info.value)


def test_syntax_errors_show_line_column_caret_and_expectation():
    msg = error_of(parse_formula, "G[0,1](x > )")
    assert msg.startswith("line 1, column 12: unexpected ')'; expected one of:")
    assert "a number" in msg and "a name" in msg
    assert msg.splitlines()[1] == "  G[0,1](x > )"
    assert msg.splitlines()[2] == "  " + " " * 11 + "^"
    msg = error_of(parse_spec, "param a = 1\nsignal x\nexport e = x +* 2\n")
    assert msg.startswith("line 3, column 15: unexpected '*'")
    assert "  export e = x +* 2" in msg
    assert "unexpected character '$'" in error_of(parse_formula, "x $ 2")


def test_type_arity_name_and_window_errors():
    assert "line 1, column 6: expected a term" in error_of(parse_formula, "x + (y > 0)")
    assert "line 1, column 8: expected a formula" in error_of(parse_formula, "G[0,1](x)")
    assert "empty window [2.0, 1.0]: expected a <= b" in error_of(parse_formula, "F[2,1](x > 0)")
    assert "window bound must be a constant" in error_of(parse_formula, "F[0,x](x > 0)")
    assert "abs() takes 1 argument(s), got 2" in error_of(parse_formula, "abs(x, y) > 0")
    spec = "signal x\ndef f(a, b) = a + b\nexport e = f(x) > 0\n"
    assert "line 3, column 12: f() takes 2 argument(s), got 1" in error_of(parse_spec, spec)
    assert "unknown name 'z'; signals are t, x" in error_of(parse_spec, "signal x\nexport e = z > 0")
    assert "unknown definition 'g'" in error_of(parse_spec, "signal x\nexport e = g(x) > 0")
    assert "needs a default" in error_of(parse_formula, "x U[0,1] (y > 0)")
    assert "'Max' needs On[a,b] before it" in error_of(parse_formula, "Max x > 0")
    assert "unknown parameter(s) zeta" in error_of(parse_spec, "param a = 1\nexport e = a", {"zeta": 1})
    assert "exports nothing" in error_of(parse_spec, "param a = 1")
