"""The attitude observers reproduce the original platform's numbers on the golden trace."""

from __future__ import annotations

import json

import numpy as np
import pytest

from quadsweep.cli.tracefile import read_trace_file, resample_query_breakpoints
from quadsweep.stl.observers import PRESETS, STAT_NAMES, observe, observer_params, table_columns


def golden_case(golden_dir, key):
    expected = json.loads((golden_dir / "expected.json").read_text())[key]
    p = expected["params"]
    params = {
        "eps": p["query_lh"],
        "T1": p["tset"],
        "T": p["tstab"],
        "d": p["query_diam"],
        "beta": p["offset_pct"],
        "alpha": p["overshoot_pct"],
        "gamma": p["rising_time_pct"],
    }
    signals = read_trace_file(golden_dir / "signals.csv")
    t = signals["t"]
    if key.endswith("t_lt_5s"):
        keep = t < 5.0
        t = t[keep]
        signals = {k: v[keep] for k, v in signals.items()}
    queries = resample_query_breakpoints(golden_dir / "queries.csv", t)
    rates = np.stack([signals[a] for a in "pqr"], axis=-1)[None]
    query = np.stack([queries[f"query_{a}"] for a in "pqr"], axis=-1)[None]
    assert len(t) == expected["n_samples"]
    return expected, observe(t, rates, query, params=params)


@pytest.mark.parametrize(
    "key", ["published_tables/full", "published_tables/t_lt_5s", "offset_5pct/full", "offset_5pct/t_lt_5s"]
)
def test_golden_statistics_match_the_original_observer(golden_dir, key):
    expected, rows = golden_case(golden_dir, key)
    for i, axis in enumerate("pqr"):
        for name in STAT_NAMES:
            want, got = expected["axes"][axis][name], rows[name][i]
            if want is None:
                assert np.isnan(got), (axis, name)
            elif isinstance(want, int):
                assert got == want, (axis, name, got, want)
            else:
                assert got == pytest.approx(want, abs=1e-6), (axis, name)


def test_golden_published_params_are_the_published_preset(golden_dir):
    expected = json.loads((golden_dir / "expected.json").read_text())["published_tables/full"]
    p = expected["params"]
    assert PRESETS["published"] == {
        "eps": p["query_lh"],
        "T1": p["tset"],
        "T": p["tstab"],
        "d": p["query_diam"],
        "alpha": p["overshoot_pct"],
        "beta": p["offset_pct"],
        "gamma": p["rising_time_pct"],
    }
    assert PRESETS["paper-text"]["d"] == 0.005 and PRESETS["paper-text"]["beta"] == 0.05


def test_minimum_robustness_signs_agree_with_the_violations(golden_dir):
    _, rows = golden_case(golden_dir, "published_tables/full")
    for i in range(3):
        assert (rows["offset_ok_min_rob"][i] < 0) == (rows["offset_violations"][i] > 0)
        assert (rows["overshoot_ok_min_rob"][i] < 0) == (rows["overshoot_violations"][i] > 0)
        assert (rows["rising_ok_min_rob"][i] < 0) == (rows["rising_not_reached"][i] > 0)


def synthetic_step(delay_samples: int, overshoot: float = 0.0, overshoot_samples: int = 5):
    """A query stepping 0 -> 0.2 at sample 100 (1 s, 100 Hz) and a rate that jumps to it
    after a delay, overshooting for a few samples first."""
    t = np.arange(300) * 0.01
    q = np.where(np.arange(300) >= 100, 0.2, 0.0)
    start = 100 + delay_samples
    x = np.where(np.arange(300) >= start, 0.2, 0.0)
    x[start : start + overshoot_samples] += overshoot
    rates = np.stack([x, np.zeros_like(t), np.zeros_like(t)], axis=-1)[None]
    query = np.stack([q, np.zeros_like(t), np.zeros_like(t)], axis=-1)[None]
    return t, rates, query


def test_hand_made_step_response_statistics():
    t, rates, query = synthetic_step(delay_samples=7, overshoot=0.05, overshoot_samples=5)
    rows = observe(t, rates, query)
    # axis p: one plateau at 1.0 s; the rate is within 5% of the query only once the
    # overshoot is over, at 1.12 s; the overshoot is 0.05 / 0.2 = 25% > 10%
    assert rows["n_stable_plateaus"][0] == 1
    assert rows["rising_reached"][0] == 1 and rows["rising_time_avg_s"][0] == pytest.approx(0.12)
    small = observe(*synthetic_step(delay_samples=7, overshoot=0.005))
    assert small["rising_time_avg_s"][0] == pytest.approx(0.07)  # 2.5% is within gamma = 5%
    assert small["overshoot_violations"][0] == 0
    assert rows["overshoot_violations"][0] == 1
    assert rows["overshoot_rel_pct_max"][0] == pytest.approx(25.0)
    assert rows["offset_violations"][0] == 0 and rows["offset_rel_pct_avg"][0] == 0.0
    # axes q and r hold 0: the first sample is not evaluated, so no plateau at all
    assert rows["n_stable_plateaus"][1] == 0 and np.isnan(rows["rising_time_avg_s"][1])
    cols = table_columns(rows)
    assert cols["ok_rise"] == 100.0 and cols["ok_overshoot"] == 0.0 and cols["ok_offset"] == 100.0
    assert cols["avg_rise"] == pytest.approx(0.12) and cols["max_overshoot"] == pytest.approx(25.0)


def test_a_rate_that_never_arrives_is_not_reached_and_fails_offset():
    t, rates, query = synthetic_step(delay_samples=250)
    rows = observe(t, rates, query)
    assert rows["rising_not_reached"][0] == 1 and rows["rising_reached"][0] == 0
    assert rows["offset_violations"][0] == 1
    assert rows["offset_rel_pct_avg"][0] == pytest.approx(100.0)
    cols = table_columns(rows)
    assert cols["ok_rise"] == 0.0 and np.isnan(cols["avg_rise"]) and cols["ok_offset"] == 0.0


def test_table_columns_follow_the_original_aggregation():
    rows = {
        "n_stable_plateaus": np.array([4, 2, 0]),
        "offset_violations": np.array([1, 2, 0]),
        "overshoot_violations": np.array([0, 1, 0]),
        "offset_rel_pct_avg": np.array([10.0, 30.0, np.nan]),
        "offset_rel_pct_max": np.array([40.0, 50.0, np.nan]),
        "overshoot_rel_pct_avg": np.array([0.0, 6.0, np.nan]),
        "overshoot_rel_pct_max": np.array([0.0, 12.0, np.nan]),
        "rising_reached": np.array([3, 0, 0]),
        "rising_not_reached": np.array([1, 2, 0]),
        "rising_time_avg_s": np.array([0.1, np.nan, np.nan]),
        "rising_time_max_s": np.array([0.2, np.nan, np.nan]),
    }
    cols = table_columns(rows)
    assert cols["ok_rise"] == pytest.approx((75.0 + 0.0) / 2)
    assert cols["ok_offset"] == pytest.approx((75.0 + 0.0) / 2)
    assert cols["ok_overshoot"] == pytest.approx((100.0 + 50.0) / 2)
    assert cols["avg_offset"] == pytest.approx(20.0) and cols["max_offset"] == pytest.approx(45.0)
    assert cols["avg_rise"] == pytest.approx(0.1) and cols["max_rise"] == pytest.approx(0.2)


def test_bad_observer_input():
    with pytest.raises(ValueError, match="stl preset: unknown value 'x'"):
        observer_params("x")
    with pytest.raises(ValueError, match="param 'zeta': unknown"):
        observer_params("published", {"zeta": 1.0})
    t = np.arange(10) * 0.01
    with pytest.raises(ValueError, match="expected equal shapes"):
        observe(t, np.zeros((1, 10, 3)), np.zeros((1, 9, 3)))
    bad = np.zeros((1, 10, 3))
    bad[0, 4, 1] = np.nan
    with pytest.raises(ValueError, match=r"column x, trace 1, row 4: value is NaN"):
        observe(t, bad, np.zeros((1, 10, 3)))
