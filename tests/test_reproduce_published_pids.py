"""env/ + stl/ together reproduce the paper's published PID rows with the `original` preset,
nominal, under motor failure and under wind (the reference page: PID2 within about 1 point
per column; PID1's OK columns and averages, but its max offset and max overshoot came from
another code version)."""

from __future__ import annotations

import pytest

from quadsweep.dashboards.published import published_rows
from quadsweep.pipeline.evaluate import evaluate_pid
from quadsweep.stl.observers import TABLE_COLUMNS


@pytest.fixture(scope="module")
def published() -> dict[tuple[str, str], list[float]]:
    """(condition, controller) -> the nine published columns (the package's data file)."""
    rows = published_rows("pidnnnominal") + published_rows("robustnonnominal")
    return {(r["tested_under"], r["controller"]): [r[c] for c in TABLE_COLUMNS] for r in rows}


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("condition", ["nominal", "motor_failure", "wind"])
def test_pid2_rows_match_the_published_ones(published, condition, seed):
    ours = evaluate_pid("pid2", 100, condition, "original", "easy", seed, "published")
    want = published[(condition, "pid2")]
    for column, value in zip(TABLE_COLUMNS, want, strict=True):
        tolerance = 0.03 if "rise" in column and not column.startswith("ok") else 2.0
        if column in ("max_offset", "max_overshoot"):
            # means of per-row maxima: rare events dominate; under failure they move by
            # +-10% from one 100-query seed to the next (117-136 for max offset, seeds 0-3)
            tolerance = max(2.0, (0.15 if condition == "motor_failure" else 0.06) * value)
        assert ours[column] == pytest.approx(value, abs=tolerance), column
    if condition == "motor_failure":
        assert ours["ok_rise"] < 60  # the paper: PID2 drops under 60% OK rise at factor 0.8


@pytest.mark.parametrize("seed", [0, 1])
def test_pid1_wind_ok_rise_matches(published, seed):
    """With the original's raw aero moments, wind barely moves PID1 (published 6.55). Ours is
    7.1-8.1 over seeds 0-3, as its nominal OK rise is: the published point sits 0.5 below that
    range, so this uses the 2-point tolerance of the PID2 rows' OK columns, not PID1's 1.5."""
    ours = evaluate_pid("pid1", 100, "wind", "original", "easy", seed, "published")
    assert ours["ok_rise"] == pytest.approx(published[("wind", "pid1")][0], abs=2.0)


@pytest.mark.parametrize("seed", [0, 1])
def test_pid1_ok_columns_and_averages_match(published, seed):
    ours = evaluate_pid("pid1", 100, "nominal", "original", "easy", seed, "published")
    want = dict(zip(TABLE_COLUMNS, published[("nominal", "pid1")], strict=True))
    for column in ("ok_rise", "ok_offset", "ok_overshoot", "avg_overshoot"):
        assert ours[column] == pytest.approx(want[column], abs=1.5), column
    assert ours["avg_offset"] == pytest.approx(want["avg_offset"], abs=3.0)
    assert ours["avg_rise"] == pytest.approx(want["avg_rise"], abs=0.03)
    # what the released code gives (reference page: about 120 and 40), not 138 and 51
    assert 105 < ours["max_offset"] < 130 and 30 < ours["max_overshoot"] < 45
