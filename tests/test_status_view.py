"""`sweep status`'s plain-text view: its columns stay aligned whatever the networks."""

from __future__ import annotations

from pathlib import Path

from quadsweep.sweep.status import SweepStatus, TrialStatus, status_lines


def trial(trial_id: str, layers: str, state: str) -> TrialStatus:
    return TrialStatus(trial_id, "td3", layers, state, 4000, 8000, 91.25, 512.0, 1, "")


def test_columns_stay_aligned_for_the_deepest_network():
    trials = [
        trial("a" * 12, "64x64x64x64", "completed"),
        trial("b" * 12, "8", "running"),
        trial("c" * 12, "", "stopped"),  # a baseline: no network
        trial("d" * 12, "16x16x16x16x16x16", "pending"),  # not shown, so it sets no width
    ]
    lines = status_lines(SweepStatus("grid", Path("/tmp/x"), None, 2, trials, None))
    header, rows = lines[1], lines[2:]
    assert len(rows) == 3
    state_at = header.index("state")
    for row, t in zip(rows, trials, strict=False):
        assert row[state_at:].startswith(t.state), (header, row)
        assert row.split()[2] == (t.layers or "-")  # the network never runs into the state
    assert len({len(r) for r in rows}) == 1
