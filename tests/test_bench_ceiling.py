"""The ceiling of ``bench/robust.py``: per (episode, axis), the best any controller judged did,
aggregated as the paper's columns. A recipe's own envelope (``seeds_ceiling_ok_sum``) is the
same function over its seeds alone, so it must lie between its best seed and the ceiling of
every controller. Real evaluations of the PIDs under gusts, on a few seeded queries."""

from __future__ import annotations

from pathlib import Path

import pytest

from bench import robust
from quadsweep.env.pid import make_controller
from quadsweep.pipeline.evaluate import evaluate_once
from quadsweep.store import schema as S

ROOT = Path(__file__).resolve().parent.parent

COLUMNS = ("ok_rise", "ok_offset", "ok_overshoot", "ok_sum", *S.AXIS_OK)


@pytest.fixture(scope="module")
def evaluations():
    """Both PIDs under the default gusts on the same six seeded queries: two controllers
    that differ on the same episodes and disturbances."""
    return {
        name: evaluate_once(make_controller(name), 6, "wind", "paper", seed=3) for name in ("pid1", "pid2")
    }


def columns(metrics: dict) -> dict:
    return {c: metrics[c] for c in COLUMNS}


def test_the_ceiling_of_one_controller_is_its_own_evaluation(evaluations):
    for evaluation in evaluations.values():
        alone = robust.ceiling([evaluation.episodes])
        assert columns(alone) == pytest.approx(columns(robust.judged(evaluation.metrics)), abs=1e-9)


def test_the_ceiling_is_at_least_each_controller_and_ignores_their_order(evaluations):
    pid1, pid2 = (evaluations[n] for n in ("pid1", "pid2"))
    both = robust.ceiling([pid1.episodes, pid2.episodes])
    assert columns(both) == pytest.approx(columns(robust.ceiling([pid2.episodes, pid1.episodes])))
    for one in (pid1, pid2):
        mine = robust.judged(one.metrics)
        assert all(both[c] >= mine[c] - 1e-9 for c in COLUMNS), (both, mine)
    # The PIDs differ on these episodes, so the envelope is above both somewhere.
    assert both["ok_sum"] > max(robust.judged(e.metrics)["ok_sum"] for e in (pid1, pid2)) + 1e-6


def test_a_recipes_envelope_lies_between_its_best_seed_and_the_ceiling_of_every_controller(evaluations):
    pid1, pid2 = (evaluations[n] for n in ("pid1", "pid2"))
    # A recipe whose two seeds flew alike (PID2's episodes twice), inside a grid that also
    # judged PID1: its envelope is its seeds' best, and no more than the grid's ceiling.
    recipe = [pid2.episodes, pid2.episodes]
    envelope = robust.ceiling(recipe)["ok_sum"]
    everyone = robust.ceiling([*recipe, pid1.episodes])["ok_sum"]
    assert robust.judged(pid2.metrics)["ok_sum"] - 1e-9 <= envelope <= everyone + 1e-9
    assert envelope == pytest.approx(robust.judged(pid2.metrics)["ok_sum"])  # copies add nothing
