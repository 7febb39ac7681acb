"""One trial of a sweep: train, checkpoint, evaluate every checkpoint under every test
condition, write the rows. PID baselines are trials with a single checkpoint (step 0)."""

from __future__ import annotations

import json
import os
import traceback
from collections.abc import Callable, Collection
from pathlib import Path
from typing import NamedTuple

import numba

from quadsweep.env.allocation import fly
from quadsweep.env.controllers import Controller
from quadsweep.env.params import get_preset
from quadsweep.env.pid import make_controller
from quadsweep.env.policy import PolicyController
from quadsweep.pipeline.checkpoint import actor_of_model
from quadsweep.pipeline.clock import NO_TIME, TrainTime
from quadsweep.pipeline.coupling import coupling_metrics
from quadsweep.pipeline.evaluate import controller_for, evaluate_controller
from quadsweep.pipeline.spec import TrialSpec
from quadsweep.pipeline.trial_state import (
    DONE,
    damaged_files,
    now,
    previous_status,
    previous_train_time,
    stored_reports,
    stored_row,
    trial_row,
)
from quadsweep.store import results as R
from quadsweep.store import schema as S
from quadsweep.store.atomic import DiskFull
from quadsweep.store.outdir import OutDir, checkpoints_in

# Called after each evaluated checkpoint with (step, {condition label: metrics}), where the
# label is the condition's name at its default severity, ``wind@1.5`` at another; the sweep
# reports these to Ray Tune.
Reporter = Callable[[int, dict[str, dict[str, float]]], None]


class TrialResult(NamedTuple):
    trial_id: str
    status: str
    error: str
    checkpoints: int
    train_wall_s: float
    train_cpu_s: float
    steps_per_s: float
    trained_steps: int  # in this call: less than total_steps when it resumed


def flying(spec: TrialSpec, controller: Controller) -> Controller:
    """``controller`` on the trial's vehicle: its commands through the trial's allocation."""
    return fly(controller, spec.allocation, spec.model)


def checkpoint_controller(out: Path, spec: TrialSpec, step: int) -> Controller:
    """The controller of a stored trial's checkpoint (a PID baseline has only itself), on
    the trial's vehicle."""
    if spec.is_baseline:
        return flying(spec, controller_for(spec.algo))
    path = OutDir(out).checkpoint(spec.trial_id, step)
    policy = controller_for(str(path), spec.obs, spec.train_condition, spec.model)
    return flying(spec, policy)


def evaluate_checkpoint(
    spec: TrialSpec,
    out: Path,
    step: int,
    controller: Controller,
    report: Reporter | None = None,
    save_trace: bool = False,
) -> dict[str, dict[str, float]]:
    """Evaluate one checkpoint under every test condition and write its rows (and, if asked,
    its traces under ``<out>/traces/``)."""
    evaluations, episodes, by_condition = [], [], {}
    preset = get_preset(spec.model)
    coupling = coupling_metrics(controller, spec.eval.query_class, spec.model)  # once: nominal probes
    for condition in spec.eval.test_conditions:
        ev = evaluate_controller(controller, spec.eval, condition, spec.model, coupling)
        label = condition.label(preset)
        if save_trace:
            R.write_trace(out, spec.trial_id, step, label, ev.trace)
        key = {"trial_id": spec.trial_id, "checkpoint_step": step, "test_condition": condition.name}
        evaluations.append({**key, **ev.metrics})
        episodes.append({**key, S.SEVERITY: ev.metrics[S.SEVERITY], **ev.episodes})
        by_condition[label] = ev.metrics
    R.write_checkpoint(out, spec.trial_id, step, evaluations, episodes)
    if report is not None:
        report(step, by_condition)
    return by_condition


def _policy_controller(spec: TrialSpec, model) -> Controller:
    actor = actor_of_model(model, spec.algo)
    return flying(spec, PolicyController(actor, spec.obs, spec.train_condition, model=spec.model))


def run_trial(
    spec: TrialSpec,
    out: str | Path,
    threads: int = 1,
    report: Reporter | None = None,
    raise_errors: bool = False,
    save_traces: Collection[int] | str = (),
    curves: bool = True,
) -> TrialResult:
    """Run (or resume) a trial; a trial that raises is recorded as failed, with no metric rows.

    ``save_traces``: checkpoint steps whose evaluation traces are written, or ``"all"``;
    ``curves``: training curves as TensorBoard event files under ``trials/<id>/tensorboard``."""
    out = Path(out)
    if not spec.is_baseline:
        from quadsweep.pipeline.model import check_hyperparams
        from quadsweep.pipeline.resume import latest_state
        from quadsweep.pipeline.train import train

        check_hyperparams(spec)  # bad input fails before anything is written
    # The trial's CPU budget binds the STL kernels' threads as well as torch's.
    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    # torch's optimizers create an (empty) inductor cache dir, in the system temp dir unless
    # told otherwise: keep it under the out dir.
    os.environ.setdefault("TORCHINDUCTOR_CACHE_DIR", str(OutDir(out.resolve()).cache("torchinductor")))
    if spec.backend == "sbx":  # JAX sizes its thread pools when it starts: bind them first
        os.environ.setdefault(
            "XLA_FLAGS",
            f"--xla_cpu_multi_thread_eigen={'false' if threads == 1 else 'true'} "
            f"intra_op_parallelism_threads={max(1, threads)}",
        )

    def wants_trace(step: int) -> bool:
        return save_traces == "all" or step in save_traces

    if not spec.is_baseline and (repaired := _repair(spec, out, threads, report, wants_trace)) is not None:
        return repaired
    od = OutDir(out)
    ckpt_dir = od.checkpoints(spec.trial_id)
    R.write_text_atomic(od.spec_file(spec.trial_id), json.dumps(json.loads(spec.canonical()), indent=2))
    started = now()
    attempts = previous_status(out, spec.trial_id)[1] + 1
    # Training time behind the stored checkpoints, over every call: a resumed trial adds to
    # what the earlier calls recorded at their last checkpoint (the steps it trains again
    # after a kill are counted again: they were spent).
    first_step = 0 if spec.is_baseline else latest_state(ckpt_dir) or 0
    earlier = previous_train_time(out, spec.trial_id) if first_step else NO_TIME
    note = stored_row(out, spec.trial_id).get("resume_note") or "" if first_step else ""
    R.write_trial(out, trial_row(spec, "running", "", started, None, earlier, 0.0, attempts, note))
    R.write_hyperparams(out, spec.trial_id, spec.hyperparams)
    total, sps, n_ckpt, trained = earlier, 0.0, 0, 0
    try:
        if spec.is_baseline:
            baseline = flying(spec, make_controller(spec.algo))
            evaluate_checkpoint(spec, out, 0, baseline, report, wants_trace(0))
            n_ckpt = 1
        else:
            done = R.evaluated_steps(out, spec.trial_id)
            for step in checkpoints_in(ckpt_dir):  # saved before the resume point, not yet evaluated
                if step <= first_step and step not in done:
                    ctl = checkpoint_controller(out, spec, step)
                    evaluate_checkpoint(spec, out, step, ctl, report, wants_trace(step))

            def on_checkpoint(step, model, this_call: TrainTime):
                # Recorded before the evaluation reports it: a scheduler may stop the trial at
                # the report, and a stopped (or failing) trial keeps what it cost.
                nonlocal total, sps
                total = earlier.plus(this_call)
                sps = (step - first_step) / this_call.wall_s if this_call.wall_s > 0 else 0.0
                R.write_trial(out, trial_row(spec, "running", "", started, None, total, sps, attempts, note))
                return evaluate_checkpoint(
                    spec, out, step, _policy_controller(spec, model), report, wants_trace(step)
                )

            curves_dir = od.curves(spec.trial_id) if curves else None
            result = train(spec, ckpt_dir, on_checkpoint, threads, curves_dir)
            this_call, trained = result.time, result.steps
            note = "; ".join(n for n in (note, result.note) if n)
            sps = trained / this_call.wall_s if this_call.wall_s > 0 else 0.0
            total = earlier.plus(this_call)
            n_ckpt = len(checkpoints_in(ckpt_dir))
        if spec.eval.falsify is not None:
            falsify_admitted(spec, out)
    except DiskFull:
        # Not the trial's failure: it stays "running" (interrupted), and the same command
        # resumes it once there is room; nothing of it is removed.
        raise
    except Exception as exc:  # recorded, and re-raised for the sweep's retries if asked
        return _failed(spec, out, exc, started, total, sps, attempts, trained, raise_errors, note)
    R.compact(out, spec.trial_id)  # an ended trial's rows in one file per kind (quadsweep.store.results)
    if not spec.is_baseline:
        from quadsweep.pipeline.resume import remove_states

        remove_states(ckpt_dir)
    R.write_trial(out, trial_row(spec, "completed", "", started, now(), total, sps, attempts, note))
    return TrialResult(spec.trial_id, "completed", "", n_ckpt, total.wall_s, total.cpu_s, sps, trained)


def _failed(spec, out, exc, started, total, sps, attempts, trained, raise_errors, note) -> TrialResult:
    R.remove_checkpoint_rows(out, spec.trial_id)
    R.write_text_atomic(OutDir(out).error_log(spec.trial_id), "".join(traceback.format_exception(exc)))
    # The exception's own text, without the notes a library appends (JAX adds a paragraph on
    # its traceback filtering, which would be all `sweep status` shows); error.log has them.
    summary = traceback.TracebackException.from_exception(exc)
    summary.__notes__ = None
    detail = "".join(summary.format_exception_only()).strip()
    R.write_trial(out, trial_row(spec, "failed", detail, started, now(), total, sps, attempts, note))
    if raise_errors:
        raise exc
    return TrialResult(spec.trial_id, "failed", detail, 0, total.wall_s, total.cpu_s, sps, trained)


def _repair(spec: TrialSpec, out: Path, threads: int, report, wants_trace) -> TrialResult | None:
    """Re-create an ended trial's damaged files (None: it had none, or it has not ended).

    Every damaged file goes. A result file is written again from its checkpoint (each missing
    evaluation re-evaluates one); a damaged checkpoint is trained again, from the start, to
    the last damaged one: the same seed and steps give the same zip. The trial keeps its
    state (completed or stopped) and its bill. A trial that has not ended only loses the
    damaged files: its resume re-creates them."""
    from quadsweep.pipeline.resume import remove_states
    from quadsweep.pipeline.train import train

    damage = damaged_files(out, spec.trial_id)
    if not damage:
        return None
    od = OutDir(out)
    ckpt_dir = od.checkpoints(spec.trial_id)
    lost = [int(d.path.stem.split("_")[1]) for d in damage if d.path.parent == ckpt_dir]
    for d in damage:
        d.path.unlink(missing_ok=True)
    if lost:
        remove_states(ckpt_dir)  # a later resume state cannot give an earlier checkpoint back
    before = stored_row(out, spec.trial_id)
    if not before and spec.total_steps in od.checkpoint_steps(spec.trial_id):
        before = {"status": "completed"}  # its row was damaged: its last checkpoint says it ended
    if before.get("status") not in DONE:
        return None
    spent = TrainTime(float(before.get("train_wall_s") or 0.0), float(before.get("train_cpu_s") or 0.0))
    attempts = int(before.get("attempts") or 0) + 1
    started = before.get("started_at") or now()

    def on_checkpoint(step, model, this_call: TrainTime):
        ctl = _policy_controller(spec, model)
        return evaluate_checkpoint(spec, out, step, ctl, report, wants_trace(step))

    if lost:
        train(spec, ckpt_dir, on_checkpoint, threads, None, until=max(lost))
        remove_states(ckpt_dir)
    done = R.evaluated_steps(out, spec.trial_id)
    for step in od.checkpoint_steps(spec.trial_id):
        if step not in done:
            evaluate_checkpoint(
                spec, out, step, checkpoint_controller(out, spec, step), report, wants_trace(step)
            )
    R.compact(out, spec.trial_id)
    R.write_hyperparams(out, spec.trial_id, spec.hyperparams)
    row = trial_row(
        spec,
        before["status"],
        "",
        started,
        now(),
        spent,
        float(before.get("steps_per_s") or 0.0),
        attempts,
        before.get("resume_note") or "",
    )
    R.write_trial(out, row)
    n = len(od.checkpoint_steps(spec.trial_id))
    rate = row["steps_per_s"]
    return TrialResult(spec.trial_id, before["status"], "", n, spent.wall_s, spent.cpu_s, rate, 0)


def admitted(
    stored: list[tuple[int, dict[str, dict]]], label: str, pid2: dict | None, is_baseline: bool, rule
) -> list[tuple[int, dict]]:
    """(step, metrics) of the stored checkpoints that ``rule`` admits against PID2's metrics
    under the test condition ``label`` (a PID's one checkpoint always)."""
    out = []
    for step, by_condition in stored:
        metrics = by_condition.get(label)
        if metrics is not None and (is_baseline or rule.admits(metrics, pid2)):
            out.append((step, metrics))
    return out


def falsify_admitted(spec: TrialSpec, out: Path) -> list[dict]:
    """``eval.falsify``: search the worst case of each checkpoint that the report's rule
    admits against PID2 under a test condition (a PID: its one checkpoint), under that
    condition; rows already stored are kept, so a resumed trial searches only what is left."""
    from quadsweep.pipeline.falsify import falsify, search_space
    from quadsweep.pipeline.selection import RULE
    from quadsweep.pipeline.worst_case_file import worst_case_dict
    from quadsweep.stl.observers import CLAUSES

    fs = spec.eval.falsify
    rows = R.read_falsification(out, spec.trial_id)
    done = {tuple(r[k] for k in S.FALSIFICATION_KEY) for r in rows}
    stored = stored_reports(out, spec)
    for condition in spec.eval.test_conditions:
        label = condition.label(get_preset(spec.model))
        pid2 = None
        if not spec.is_baseline:
            reference = flying(spec, make_controller("pid2"))
            pid2 = evaluate_controller(reference, spec.eval, condition, spec.model).metrics
        for step, metrics in admitted(stored, label, pid2, spec.is_baseline, RULE):
            key = (
                spec.trial_id,
                step,
                condition.name,
                metrics[S.SEVERITY],
                fs.optimizer,
                fs.budget,
                fs.seed,
                fs.objective,
            )
            if key in done:
                continue
            space = search_space(
                spec.eval.query_class,
                condition.name,
                condition.severity,
                spec.model,
                horizon_s=spec.eval.horizon_s,
            )
            ctl = checkpoint_controller(out, spec, step)
            res = falsify(ctl, space, fs.budget, fs.optimizer, fs.seed, fs.objective, spec.eval.stl_preset)
            per_clause = res.worst_margins.min(axis=0)
            about = {"controller": spec.algo if spec.is_baseline else f"{spec.trial_id}@{step}"}
            rows.append(
                {
                    **dict(zip(S.FALSIFICATION_KEY, key, strict=True)),
                    S.WORST_ROBUSTNESS: res.worst_value,
                    **{f"worst_{c}": float(v) for c, v in zip(CLAUSES, per_clause, strict=True)},
                    "worst_axis": "pqr"[res.worst_axis],
                    "worst_clause": CLAUSES[res.worst_clause],
                    "tried": res.tried,
                    "violating": res.violating,
                    "search_s": res.search_s,
                    "worst_case_json": json.dumps(worst_case_dict(space, res.worst, **about)),
                }
            )
            R.write_falsification(out, spec.trial_id, rows)  # after each search: resumable
    return rows
