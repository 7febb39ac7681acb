"""``sweep run --only``: a part of a grid is the same trials, under the same rule, as inside it."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from quadsweep.cli.app import app
from quadsweep.sweep.grid import GridError, load_grid, parse_grid
from quadsweep.sweep.grid_part import select_points
from quadsweep.sweep.orchestrate import scheduling_order

PAPER_FAST = Path(__file__).resolve().parents[1] / "grids" / "paper-fast.yaml"


def test_a_bracket_keeps_the_whole_grids_ids_and_scheduler():
    grid = load_grid(PAPER_FAST)
    part = select_points(grid, ["algo=td3", "train_condition=nominal"])
    whole = {s.trial_id: s for s in grid.trials}
    assert len(part.trials) == 60 and not part.baselines
    assert all(s.algo == "td3" and s.train_condition == "nominal" for s in part.trials)
    assert all(whole[s.trial_id] == s for s in part.trials)
    assert part.tune == grid.tune and part.resources == grid.resources
    assert {grid.tune.bracket_of(s) for s in part.trials} == {("td3", "nominal")}


def test_the_pids_are_points_of_the_algo_axis():
    grid = load_grid(PAPER_FAST)
    part = select_points(grid, ["algo=pid1,pid2"])
    assert not part.trials and [s.trial_id for s in part.baselines] == [s.trial_id for s in grid.baselines]
    twice = select_points(grid, ["algo=sac", "algo=ddpg", "train_condition=wind"])  # a key twice: either
    listed = select_points(grid, ["algo=sac,ddpg", "train_condition=wind"])
    assert len(twice.trials) == len(listed.trials) == 40


def test_the_brackets_cover_the_grid_once():
    grid = load_grid(PAPER_FAST)
    parts = [
        select_points(grid, [f"algo={a}", f"train_condition={c}"])
        for a, c in sorted({grid.tune.bracket_of(s) for s in grid.trials})
    ]
    ids = [s.trial_id for p in parts for s in p.trials]
    assert sorted(ids) == sorted(s.trial_id for s in grid.trials)


def test_a_part_starts_in_the_order_the_whole_grid_gives_its_trials():
    grid = load_grid(PAPER_FAST)
    part = select_points(grid, ["algo=sac", "train_condition=nominal"])
    chosen = {s.trial_id for s in part.trials}
    whole_order = [s.trial_id for s in scheduling_order(grid.tune, list(grid.trials)) if s.trial_id in chosen]
    assert [s.trial_id for s in scheduling_order(part.tune, list(part.trials))] == whole_order


def test_no_selection_is_the_whole_grid():
    grid = load_grid(PAPER_FAST)
    assert select_points(grid, []) is grid


@pytest.mark.parametrize(
    "entries, message",
    [
        (["colour=red"], "--only colour: unknown key; expected one of algo, layers, obs, train_condition"),
        (["algo=a2c"], "not a value of the grid; expected one of pid1, pid2, sac, td3, ddpg, ppo"),
        (["train_condition"], "--only: expected KEY=VALUE[,VALUE...], got 'train_condition'"),
        (["algo=ppo", "train_condition=wind"], "no point of the grid has all of these values"),
    ],
)
def test_bad_selections_get_one_line(entries, message):
    with pytest.raises(GridError, match=None) as caught:
        select_points(load_grid(PAPER_FAST), entries)
    assert message in str(caught.value) and "\n" not in str(caught.value)


def test_the_cli_refuses_a_bad_key_in_one_line_and_writes_nothing(tmp_path):
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["run", str(PAPER_FAST), "--only", "algo=a2c", "--out", str(out)])
    assert result.exit_code == 2
    assert result.output.count("\n") == 1 and "expected one of pid1, pid2, sac" in result.output
    assert not out.exists()


def test_a_dry_run_prices_the_part_alone(tmp_path):
    out = tmp_path / "out"
    runner = CliRunner()
    whole = runner.invoke(app, ["run", str(PAPER_FAST), "--dry-run", "--out", str(out)])
    part = runner.invoke(app, ["run", str(PAPER_FAST), "--dry-run", "--out", str(out), "--only", "algo=pid1"])
    assert whole.exit_code == 0 and part.exit_code == 0, part.output
    assert "322" in whole.output and "322" not in part.output
    assert not out.exists()


def test_seeds_and_shaping_axes_are_keys_where_the_grid_varies_them():
    grid = parse_grid(
        {
            "name": "g",
            "axes": {"algo": ["td3"], "seed": [0, 1, 2], "overshoot_penalty": [1.0, 2.0]},
            "total_steps": 300,
            "checkpoints": 3,
        }
    )
    part = select_points(grid, ["seed=1,2", "overshoot_penalty=2.0"])
    assert sorted(s.seed for s in part.trials) == [1, 2]
    assert {s.overshoot_penalty for s in part.trials} == {2.0}
