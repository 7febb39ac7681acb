"""Hand-worked values for every operator, Boolean and robust, on tiny traces: windows past
either end of the trace, negative offsets, instants between samples, both evaluators."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadsweep.stl.fast import evaluate_fast
from quadsweep.stl.parser import parse_formula
from quadsweep.stl.reference import evaluate_reference
from quadsweep.stl.signals import TraceBatch

INF = math.inf
X = [1.0, 3.0, 2.0, 5.0]
Y = [0.0, 1.0, 0.0, 1.0]
UNIFORM = TraceBatch(np.array([0.0, 1.0, 2.0, 3.0]), {"x": X, "y": Y})
NONUNIFORM = TraceBatch(np.array([0.0, 0.5, 2.0, 3.0]), {"x": X, "y": Y})

CASES = [
    # (formula, robust, expected on UNIFORM)
    ("abs(x - 4) + min(x, 2) * max(y, 0.5) / 2", False, [3.25, 2.0, 2.5, 2.0]),
    ("ite(y > 0.5, x, -x)", False, [-1.0, 3.0, -2.0, 5.0]),
    ("On[0,1] Max x", False, [3.0, 3.0, 5.0, 5.0]),  # the last value holds past the end
    ("On[-1,0] Min x", False, [-INF, 1.0, 2.0, 2.0]),  # the default before the start
    ("On[0.5,1.5] Max x", False, [3.0, 3.0, 5.0, 5.0]),  # the value in force at t + 0.5
    ("Lookup[-1](7) x", False, [7.0, 1.0, 3.0, 2.0]),
    ("Lookup[-0.5](7) x", False, [7.0, 1.0, 3.0, 2.0]),
    ("(t U{inf}[0,2] (x > 2.5)) - t", False, [1.0, 0.0, 1.0, 0.0]),
    ("(Max x) U{-1}[1,2] (y > 0.5)", False, [3.0, 5.0, 5.0, 5.0]),
    ("(Max x) U{-1}[1,2] (y > 5)", False, [-1.0, -1.0, -1.0, -1.0]),
    ("G[0,1](x > 1.5)", False, [False, True, True, True]),
    ("G[0,1](x > 1.5)", True, [-0.5, 0.5, 0.5, 3.5]),
    ("F[1,2](x > 4)", False, [False, True, True, True]),
    ("F[1,2](x > 4)", True, [-1.0, 1.0, 1.0, 1.0]),
    ("F[-2,-1](x > 2.5)", False, [False, False, True, True]),
    ("F[-2,-1](x > 2.5)", True, [-INF, -1.5, 0.5, 0.5]),
    ("On[0,1] Forall (y > 0.5)", False, [False, False, False, True]),
    ("On[0,1] Exists (y > 0.5)", False, [True, True, True, True]),
    ("(x > 1.5) -> (y > 0.5)", False, [True, True, False, True]),
    ("(x > 1.5) -> (y > 0.5)", True, [0.5, 0.5, -0.5, 0.5]),
    ("!(x >= 3) & (x <= 3)", False, [True, False, True, False]),
    ("!(x >= 3) & (x <= 3)", True, [2.0, 0.0, 1.0, -2.0]),
    ("(x > 1.5) U[1,2] (y > 0.5)", False, [False, True, True, True]),
    ("(x > 1.5) U[1,2] (y > 0.5)", True, [-0.5, 0.5, 0.5, 3.5]),
    ("(x > 1.5) Uavg[1,2] (y > 0.5)", False, [False, True, True, True]),
    ("(x > 1.5) Uavg[1,2] (y > 0.5)", True, [-0.5, 0.0, 0.5, 3.5]),
    ("(x > 4) U{true}[1,2] (y > 0.5)", False, [False, True, True, True]),
    ("(x > 4) U{true}[1,2] (y > 0.5)", True, [-1.0, 1.0, 1.0, 1.0]),
    ("(x > 4) U{true}[1,2] (y > 5)", True, [INF, INF, INF, INF]),
    ("(Exists (x > 4)) U{true}[0,1] (y > 0.5)", False, [False, False, True, True]),
    ("true", True, [INF] * 4),
    ("false", True, [-INF] * 4),
]


@pytest.mark.parametrize("formula, robust, expected", CASES)
@pytest.mark.parametrize("evaluate", [evaluate_fast, evaluate_reference], ids=["fast", "reference"])
def test_hand_worked_values(formula, robust, expected, evaluate):
    got = evaluate(parse_formula(formula), UNIFORM, robust)[0]
    assert got.tolist() == expected


@pytest.mark.parametrize("evaluate", [evaluate_fast, evaluate_reference], ids=["fast", "reference"])
def test_windows_on_a_nonuniform_time_base(evaluate):
    # t = 0, 0.5, 2, 3: [0, 1] covers the samples at 0 and 0.5; [0.5, 1.5] only the one at 0.5
    assert evaluate(parse_formula("On[0,1] Max x"), NONUNIFORM)[0].tolist() == [3, 3, 5, 5]
    # at t = 0.5 the window [-0.5, 0] starts before the trace: the default is in it
    assert evaluate(parse_formula("On[-1,-0.5] Min x"), NONUNIFORM)[0].tolist() == [-INF, -INF, 3, 2]
    assert evaluate(parse_formula("(t U{inf}[0,2] (x > 2.5)) - t"), NONUNIFORM)[0].tolist() == [
        0.5,
        0.0,
        1.0,
        0.0,
    ]


def test_signal_defaults_are_per_signal():
    batch = TraceBatch(np.array([0.0, 1.0]), {"x": [1.0, 2.0]}, defaults={"x": 0.25})
    assert evaluate_fast(parse_formula("On[-1,0] Min x"), batch)[0].tolist() == [0.25, 1.0]
    assert evaluate_reference(parse_formula("On[-1,0] Min x"), batch)[0].tolist() == [0.25, 1.0]


def test_float_noise_on_window_ends_is_tolerated():
    t = np.cumsum([0.0] + [0.03] * 9)  # 0.09 is 0.09000000000000001 here
    batch = TraceBatch(t, {"x": np.arange(10.0)})
    got = evaluate_fast(parse_formula("On[0.06,0.09] Min x"), batch)[0]
    assert got.tolist() == [2.0, 3, 4, 5, 6, 7, 8, 9, 9, 9]


def test_bad_traces_name_the_column_and_row():
    with pytest.raises(ValueError, match=r"column t, row 2: unsorted time"):
        TraceBatch(np.array([0.0, 2.0, 1.0]), {"x": [1.0, 2.0, 3.0]})
    with pytest.raises(ValueError, match=r"column t, row 1: duplicate time"):
        TraceBatch(np.array([0.0, 0.0]), {"x": [1.0, 2.0]})
    with pytest.raises(ValueError, match=r"column x: expected 3 samples"):
        TraceBatch(np.array([0.0, 1.0, 2.0]), {"x": [1.0, 2.0]})
    with pytest.raises(ValueError, match=r"column x, row 1: value is NaN"):
        TraceBatch(np.array([0.0, 1.0]), {"x": [1.0, math.nan]})
    with pytest.raises(ValueError, match=r"missing signal column\(s\) y"):
        evaluate_fast(parse_formula("y > 0"), TraceBatch(np.array([0.0]), {"x": [1.0]}))
