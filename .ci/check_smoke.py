"""CI check of the smoke sweep's database: every trial completed, the expected number of
evaluation rows, and the two workers' trials overlapping in time."""

from __future__ import annotations

import sys

from quadsweep.store.database import open_readonly
from quadsweep.sweep.grid import load_grid


def main(out: str, grid_file: str = "grids/smoke.yaml") -> None:
    grid = load_grid(grid_file)
    con = open_readonly(out)
    statuses = con.execute("SELECT status, count(*) FROM trials GROUP BY 1").fetchall()
    expected_trials = len(grid.all_trials)
    assert statuses == [("completed", expected_trials)], f"trials: {statuses}, expected {expected_trials}"
    n_cond = len(grid.trials[0].eval.test_conditions)
    expected = sum(t.checkpoints for t in grid.trials) * n_cond + len(grid.baselines) * n_cond
    (rows,) = con.execute("SELECT count(*) FROM evaluations").fetchall()[0]
    assert rows == expected, f"evaluations: {rows} rows, expected {expected}"
    (episodes,) = con.execute("SELECT count(*) FROM episodes").fetchall()[0]
    assert episodes == expected * grid.trials[0].eval.queries * 3, f"episodes: {episodes}"
    (overlaps,) = con.execute(
        "SELECT count(*) FROM trials a JOIN trials b ON a.trial_id < b.trial_id "
        "WHERE a.started_at < b.finished_at AND b.started_at < a.finished_at"
    ).fetchall()[0]
    assert overlaps > 0, "no two trials ran at the same time: the second worker did nothing"
    con.close()
    print(
        f"smoke sweep ok: {expected_trials} trials completed, {rows} evaluations, "
        f"{episodes} episode rows, {overlaps} overlapping trial pairs"
    )


if __name__ == "__main__":
    main(*sys.argv[1:])
