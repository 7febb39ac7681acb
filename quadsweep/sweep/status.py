"""Where a sweep stands, from what is on disk alone: the plan ``<out>/sweep.json`` written by
``sweep run``, each trial's ``results/<id>/trial.parquet`` and evaluation files, and the
owner lock. No Ray, no database: it works during a sweep, after a crash, and on a cluster's
shared out dir.

A trial's state is its row's status, except that a ``running`` row with no live sweep owning
the out dir is ``interrupted`` (its driver died: re-running resumes it), and a planned trial
with no row yet is ``pending``.
"""

from __future__ import annotations

import json
from datetime import UTC
from pathlib import Path
from typing import NamedTuple

from quadsweep.errors import InputError
from quadsweep.store.outdir import PLAN as PLAN_NAME
from quadsweep.store.outdir import OutDir
from quadsweep.store.results import write_text_atomic

STATES = ("completed", "stopped", "running", "interrupted", "failed", "pending")


class TrialStatus(NamedTuple):
    trial_id: str
    algo: str
    layers: str
    state: str
    last_step: int | None  # the last evaluated checkpoint
    total_steps: int
    stl_score: float | None  # of the last evaluated checkpoint, under its first test condition
    steps_per_s: float | None
    attempts: int
    error: str


class SweepStatus(NamedTuple):
    name: str
    out: Path
    owner: str | None  # "host H pid P" of the live sweep, None when none runs
    workers: int | None
    trials: list[TrialStatus]
    eta_min: float | None
    damaged: list[str] = []  # one line per file that cannot be read whole

    def counts(self) -> dict[str, int]:
        return {s: sum(t.state == s for t in self.trials) for s in STATES}


def write_plan(out: Path, name: str, trials: list[dict], workers: int) -> None:
    """The sweep's plan (its trials, their total steps, the workers), for ``sweep status``."""
    write_text_atomic(
        OutDir(out).plan, json.dumps({"name": name, "workers": workers, "trials": trials}, indent=1)
    )


def eta_minutes(remaining_running: float, pending_steps: float, total_rate: float) -> float | None:
    """Minutes left: the running trials' remaining steps plus the pending ones, at the running
    trials' summed rate (steps/s); None while nothing measures a rate."""
    if total_rate <= 0:
        return None
    return (remaining_running + pending_steps) / total_rate / 60.0


def _last_evaluation(out: Path, trial_id: str) -> tuple[int | None, float | None, float | None]:
    """(step, stl_score, mtime) of a trial's last evaluated checkpoint."""
    from quadsweep.store.results import last_evaluated

    rows, mtime = last_evaluated(out, trial_id)
    if not rows:
        return None, None, None
    first = next((r for r in rows if r["test_condition"] == "nominal"), rows[0])
    score = None if first["stl_score"] != first["stl_score"] else first["stl_score"]
    return first["checkpoint_step"], score, mtime


def read_status(out: str | Path) -> SweepStatus:
    """The status of the sweep (or single trial) in ``out``."""
    from quadsweep.store.results import read_trial_rows
    from quadsweep.sweep.ownership import live_owner

    out = Path(out)
    if not out.is_dir():
        raise InputError(f"{out}: no such directory")
    od = OutDir(out)
    plan = json.loads(od.plan.read_text()) if od.plan.exists() else {}
    if not plan and not od.results.is_dir():
        raise InputError(f"{out}: not a sweep or trial output directory (no {PLAN_NAME}, no results/)")
    owner = live_owner(out)
    planned = {t["trial_id"]: t for t in plan.get("trials", [])}
    rows = read_trial_rows(od)
    trials = []
    for trial_id in list(planned) + [i for i in rows if i not in planned]:
        row, meta = rows.get(trial_id), planned.get(trial_id, {})
        if row is None:
            trials.append(
                TrialStatus(
                    trial_id,
                    meta.get("algo", "?"),
                    meta.get("layers", ""),
                    "pending",
                    None,
                    int(meta.get("total_steps", 0)),
                    None,
                    None,
                    0,
                    "",
                )
            )
            continue
        step, score, mtime = _last_evaluation(out, trial_id)
        state = row["status"]
        rate = row["steps_per_s"] or None
        if state == "running":
            if owner is None:
                state = "interrupted"
            if step and mtime and row["started_at"] is not None:
                elapsed = mtime - row["started_at"].replace(tzinfo=UTC).timestamp()
                rate = step / elapsed if elapsed > 0 else None
        trials.append(
            TrialStatus(
                trial_id,
                row["algo"],
                row["layers"],
                state,
                step,
                int(row["total_steps"]),
                score,
                rate,
                int(row["attempts"] or 0),
                row["error"] or "",
            )
        )
    running = [t for t in trials if t.state == "running"]
    remaining = sum(max(0, t.total_steps - (t.last_step or 0)) for t in running)
    pending = sum(t.total_steps for t in trials if t.state in ("pending", "interrupted"))
    eta = eta_minutes(remaining, pending, sum(t.steps_per_s or 0.0 for t in running)) if owner else None
    from quadsweep.pipeline.trial_state import damaged_files

    every = sorted(set(od.trial_ids()) | set(od.trained_ids()))
    damaged = [d.line() for trial_id in every for d in damaged_files(out, trial_id)]
    return SweepStatus(plan.get("name", out.name), out, owner, plan.get("workers"), trials, eta, damaged)


def status_json(status: SweepStatus) -> dict:
    return {
        "name": status.name,
        "out": str(status.out),
        "owner": status.owner,
        "workers": status.workers,
        "counts": status.counts(),
        "eta_min": status.eta_min,
        "trials": [t._asdict() for t in status.trials],
        "damaged": status.damaged,
    }


def status_lines(status: SweepStatus) -> list[str]:
    """The plain-text view: a summary line, then one line per trial that is not pending."""
    counts = status.counts()
    where = f"running ({status.owner})" if status.owner else "no sweep running"
    eta = f", ETA {status.eta_min:.1f} min" if status.eta_min is not None else ""
    shown = [t for t in status.trials if t.state != "pending"]
    # as wide as the longest network shown (64x64x64x64 is 11 characters), and two spaces
    width = max([len("layers"), *(len(t.layers or "-") for t in shown)]) + 2
    lines = [
        f"{status.name}: {where}; " + ", ".join(f"{n} {s}" for s, n in counts.items() if n) + eta,
        f"{'trial':<13}{'algo':<6}{'layers':<{width}}{'state':<13}{'checkpoint':>16}{'stl_score':>11}{'steps/s':>9}",
    ]
    for t in shown:
        ckpt = "-" if t.last_step is None else f"{t.last_step}/{t.total_steps}" if t.total_steps else "0"
        score = "-" if t.stl_score is None else f"{t.stl_score:.1f}"
        rate = "-" if not t.steps_per_s else f"{t.steps_per_s:.0f}"
        layers = t.layers or "-"
        lines.append(
            f"{t.trial_id:<13}{t.algo:<6}{layers:<{width}}{t.state:<13}{ckpt:>16}{score:>11}{rate:>9}"
        )
        if t.error:
            lines.append(f"    error: {t.error.splitlines()[-1]}")
    if status.damaged:
        lines.append(f"{len(status.damaged)} damaged file(s); `sweep run` on this grid re-creates them:")
        lines += [f"  {line}" for line in status.damaged]
    return lines
