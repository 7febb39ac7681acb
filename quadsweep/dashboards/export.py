"""A sweep's record (:mod:`quadsweep.store.record`) as its report needs it: the report's
selection is made first, so that the checkpoints a table can select, and the test-query
evaluations the report made of them, travel with the rows.

The tables select within an algorithm and a training condition, against PID2 under each
test condition: a bracket of the paper's grid (``--only algo=A --only train_condition=C``)
selects alone what it selects inside the whole study, provided its out dir holds the PIDs'
rows (merge the PIDs' record into it first; :func:`export_record` says when they are missing).
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

from quadsweep.dashboards.paper import build_paper
from quadsweep.dashboards.tables import build_report, load_rows
from quadsweep.pipeline.checkpoint import actor_only
from quadsweep.pipeline.spec import BASELINES
from quadsweep.store.outdir import OutDir
from quadsweep.store.record import RecordSummary, ended_trials, write_record


class ExportSummary(NamedTuple):
    record: RecordSummary
    without_pid2: bool  # networks selected against no PID2: their selection may differ in a study


def selectable_checkpoints(out: Path, test_seed: int) -> set[tuple[str, int]]:
    """(trial id, step) of every checkpoint a row of ``sweep report`` or ``sweep report
    --paper`` shows; both reports run on the test queries of ``test_seed``, which keeps their
    evaluations in the out dir."""
    found = set()
    for report in (build_paper(out, test_seed), build_report(out, test_seed)):
        for rows in report.tables.values():
            found |= {(r["trial_id"], r["checkpoint_step"]) for r in rows if r.get("trial_id")}
    return found


def export_record(out: str | Path, dest: str | Path, test_seed: int = 1000, name: str = "") -> ExportSummary:
    """Write ``out``'s record to ``dest``: its ended trials' rows and specs, the checkpoints its
    reports can select (their actors alone) and the test evaluations those reports made."""
    out = Path(out)
    algos = {r["algo"] for r in load_rows(out)}
    ended, _ = ended_trials(out)
    od = OutDir(out)
    chosen = set(ended)
    checkpoints = {
        (tid, step): actor_only(od.checkpoint(tid, step))
        for tid, step in sorted(selectable_checkpoints(out, test_seed))
        if tid in chosen and od.checkpoint(tid, step).is_file()
    }
    summary = write_record(out, dest, checkpoints, name or out.name)
    return ExportSummary(summary, bool(algos - set(BASELINES)) and "pid2" not in algos)
