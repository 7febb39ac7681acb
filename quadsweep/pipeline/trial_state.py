"""What an out dir says of one trial: its directories, its row (status, attempts, when it
started, how long it trained), its stored reports and damaged files, and the spec a
checkpoint belongs to. The trial's run (:mod:`quadsweep.pipeline.trial`) writes these;
the sweep reads them to decide what to run, resume or replay."""

from __future__ import annotations

import json
from datetime import UTC, datetime
from pathlib import Path

from quadsweep.env.conditions import Condition
from quadsweep.env.params import get_preset
from quadsweep.pipeline.clock import TrainTime
from quadsweep.pipeline.spec import TrialSpec, package_version
from quadsweep.store import results as R
from quadsweep.store import schema as S
from quadsweep.store.outdir import OutDir, out_dir_of_checkpoint, resume_files, resume_steps


def trial_paths(out: Path | OutDir, spec: TrialSpec) -> tuple[Path, Path]:
    """(trial directory, checkpoint directory) of a trial (:class:`OutDir`'s)."""
    od = OutDir(out)
    return od.trial_dir(spec.trial_id), od.checkpoints(spec.trial_id)


DONE = ("completed", "stopped")  # states a sweep does not run again


def mark_stopped(out: Path, trial_id: str) -> None:
    """Record that the sweep's scheduler stopped a running trial early: its evaluated
    checkpoints stay (they are candidates like any other), and a re-run does not train it on."""
    from quadsweep.pipeline.resume import remove_states

    row = stored_row(out, trial_id)
    if row["status"] == "running":  # not if it completed (or failed) meanwhile
        R.compact(out, trial_id)
        row = {column: row.get(column) for column in S.TRIALS}  # a row of an older schema too
        R.write_trial(out, {**row, "status": "stopped", "finished_at": now()})
        remove_states(OutDir(out).checkpoints(trial_id))


def stored_reports(out: Path, spec: TrialSpec) -> list[tuple[int, dict[str, dict]]]:
    """The (step, {condition label: metrics}) a finished trial reported, from its files, in
    step order: what the sweep replays to a search or scheduler instead of training again."""
    preset = get_preset(spec.model)
    by_step: dict[int, dict[str, dict]] = {}
    for row in R.read_evaluations(out, spec.trial_id):
        name = row["test_condition"]
        label = Condition(name, None if name == "nominal" else row[S.SEVERITY]).label(preset)
        by_step.setdefault(row["checkpoint_step"], {})[label] = row
    return sorted(by_step.items())


def damaged_files(out: Path, trial_id: str) -> list[R.Damage]:
    """Every file of a trial that cannot be read whole: its result files (their footers), its
    checkpoint zips and resume state (their directories). A re-run re-creates each
    (:func:`repair`)."""
    found = R.damaged_results(out, trial_id)
    od = OutDir(out)
    zips = list(od.checkpoint_steps(trial_id).values())
    # the latest committed resume state, found by name (pipeline.resume, which reads it, imports torch)
    if (at := max(resume_steps(od.checkpoints(trial_id)), default=None)) is not None:
        zips.append(resume_files(od.checkpoints(trial_id), at)[0])
    for path in zips:
        if (reason := R.zip_damage(path)) is not None:
            found.append(R.Damage(trial_id, path, reason))
    return found


def spec_of_checkpoint(path: Path) -> TrialSpec | None:
    """The spec of the trial a checkpoint zip belongs to: the one it carries, else its trial
    directory's ``spec.json``; None for a zip that has neither."""
    from quadsweep.pipeline.checkpoint import read_checkpoint

    carried = read_checkpoint(path).spec if Path(path).is_file() else None
    if carried is not None:
        return TrialSpec.from_stored(carried)
    found = out_dir_of_checkpoint(path)
    if found is None or not found[0].spec_file(found[1]).is_file():
        return None
    return TrialSpec.from_stored(json.loads(found[0].spec_file(found[1]).read_text()))


def now() -> datetime:
    return datetime.now(UTC).replace(tzinfo=None)


def stored_row(out: Path, trial_id: str) -> dict:
    """The trial's row as its last run wrote it; {} if it never ran."""
    return R.read_trial_row(out, trial_id) or {}


def previous_status(out: Path, trial_id: str) -> tuple[str, int]:
    """(status, attempts) recorded by earlier runs of a trial; ("", 0) if none."""
    row = stored_row(out, trial_id)
    return row.get("status", ""), int(row.get("attempts") or 0)


def previous_started(out: Path, trial_id: str):
    """When the latest earlier run of a trial started (None if it never ran)."""
    return stored_row(out, trial_id).get("started_at")


def previous_train_time(out: Path, trial_id: str) -> TrainTime:
    """The training time earlier runs of a trial recorded (up to their last checkpoint)."""
    row = stored_row(out, trial_id)
    return TrainTime(float(row.get("train_wall_s") or 0.0), float(row.get("train_cpu_s") or 0.0))


def trial_row(
    spec: TrialSpec,
    status: str,
    error: str,
    started,
    finished,
    trained: TrainTime,
    sps,
    attempts: int,
    resume_note: str = "",
) -> dict:
    return {
        "trial_id": spec.trial_id,
        "algo": spec.algo,
        "layers": spec.layers_text(),
        "n_layers": 0 if spec.is_baseline else len(spec.layers),
        "width": 0 if spec.is_baseline else max(spec.layers),
        "obs": spec.obs,
        "train_condition": spec.train_condition,
        "train_severity": spec.train_severity_value(),
        "model": spec.model,
        "seed": spec.seed,
        "total_steps": 0 if spec.is_baseline else spec.total_steps,
        "checkpoints": 1 if spec.is_baseline else spec.checkpoints,
        "status": status,
        "error": error,
        "attempts": attempts,
        "started_at": started,
        "finished_at": finished,
        "train_wall_s": trained.wall_s,
        "train_cpu_s": trained.cpu_s,
        "steps_per_s": sps,
        "spec_json": spec.canonical(),
        "package_version": package_version(),
        "resume_note": resume_note,
    }
