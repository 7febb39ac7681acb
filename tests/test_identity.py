"""Trial identity: every shipped grid keeps the trial ids recorded in ``data/trial_ids.json``.

A trial's id is the hash of what it trains and how it is judged (``TrialSpec.trial_id``).
Moving code, renaming a module or refactoring the spec must not move it: a moved id files
finished trials as new ones and trains them again. A change that means a trial trains
something else gives it a new id on purpose, and updates the recorded file in the same
commit, saying why in ``CHANGELOG.md``.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import SHIPPED_GRIDS

from quadsweep.sweep.grid import load_grid

ROOT = Path(__file__).resolve().parents[1]
RECORDED = json.loads((ROOT / "tests" / "data" / "trial_ids.json").read_text())


def test_every_shipped_grid_is_recorded():
    assert sorted(RECORDED) == sorted(SHIPPED_GRIDS)


@pytest.mark.parametrize("name", sorted(RECORDED))
def test_a_shipped_grid_keeps_its_trial_ids(name):
    grid = load_grid(SHIPPED_GRIDS[name])
    assert sorted(t.trial_id for t in grid.all_trials) == RECORDED[name]


SPEC_IDS = json.loads((ROOT / "tests" / "data" / "spec_ids.json").read_text())


def test_specs_of_every_kind_keep_their_trial_ids():
    """315 specs over algorithms, baselines, observation sets, training conditions (a
    mixture too), backends, studies, rewards, shaping, schedules, vehicles, falsification
    and noise: the ids recorded when the identity came from per-field branches."""
    from quadsweep.pipeline.spec import TrialSpec

    moved = [c["spec"] for c in SPEC_IDS if TrialSpec.from_dict(c["spec"]).trial_id != c["trial_id"]]
    assert not moved and len(SPEC_IDS) == 315
