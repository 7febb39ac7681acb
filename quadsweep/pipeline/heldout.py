"""A stored checkpoint judged again on fresh test queries: the figure a report states, never
the one it selected on.

A sweep's evaluations are its validation set: the report's rule selects checkpoints on them.
Each selected checkpoint (and each PID) is then evaluated on the queries of another seed,
under the same condition and severity, and those numbers are the ones reported. An
evaluation costs a fraction of a second, and a report states the same rows again and again,
so each is kept (``OutDir.test_evaluation``, one small Parquet file per checkpoint, condition,
severity and seed, written atomically): the first report pays, later ones read. The same
checkpoint and seed give the same numbers on any machine, so a kept file is never stale.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from quadsweep.env.conditions import Condition
from quadsweep.pipeline.evaluate import evaluate_controller
from quadsweep.pipeline.spec import TrialSpec
from quadsweep.pipeline.trial import checkpoint_controller
from quadsweep.store import results as R


def heldout_metrics(
    out: Path, spec: TrialSpec, step: int, condition: str, severity: float | None, seed: int
) -> dict[str, float]:
    """Checkpoint ``step`` of the stored trial ``spec`` under ``condition`` at ``severity``,
    on the test queries of ``seed``: its evaluation row (kept after the first call)."""
    kept = R.read_test_evaluation(out, spec.trial_id, step, condition, severity, seed)
    if kept is not None:
        return kept
    ev = dataclasses.replace(spec.eval, eval_seed=seed)
    ctl = checkpoint_controller(out, spec, step)
    cond = Condition(condition, None if condition == "nominal" else severity)
    metrics = evaluate_controller(ctl, ev, cond, spec.model).metrics
    R.write_test_evaluation(out, spec.trial_id, step, condition, severity, seed, metrics)
    return metrics
