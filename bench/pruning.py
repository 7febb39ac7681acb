"""Benchmark of early stopping: one grid of 8 learned trials (TD3, multi-axis queries, 32x32,
8 seeds, the paper's reward unless ``--overshoot-penalty W``) run five ways in one
benchmark run: every trial to the end with SB3; ASHA with SB3
and with SBX at the same number of gradient updates (8 every 8 steps), each ranking trials on
the latest checkpoint's ``stl_score/nominal`` (the default) and on the best so far
(``stl_score_best/nominal``, what the report selects on). For each:
the training CPU-seconds (the trials' ``train_wall_s``, one CPU each) and the best
``stl_score``, selected on the stored evaluations (the validation queries) and then measured
on fresh test queries (``--test-seed``), with the CPU-hours of ``grids/paper.yaml``
projected from the measured fractions.

Usage: ``python bench/pruning.py [--json] [--quick]``; the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
from pathlib import Path

from common import report  # noqa: I001 (this folder's helper, before it leaves the path)

sys.path[:] = [p for p in sys.path if not p.endswith("bench")]

from pipelines import schema as S  # noqa: E402
from pipelines.database import open_readonly  # noqa: E402
from pipelines.evaluate import evaluate_controller  # noqa: E402
from pipelines.spec import TrialSpec  # noqa: E402
from pipelines.trial import checkpoint_controller  # noqa: E402
from sweep.grid import parse_grid  # noqa: E402
from sweep.orchestrate import run_sweep  # noqa: E402

PAPER_CPU_HOURS = 1244.0  # `sweep run grids/paper.yaml --dry-run`, full training, this machine
TEST_SEED = 1000


def grid(
    name: str, steps: int, checkpoints: int, backend: str, scheduler: str, metric: str, penalty: float
) -> dict:
    hyper = {"learning_starts": 1000, "batch_size": 256}
    if backend == "sbx":  # the same updates, in batches: what makes SBX fast
        hyper.update(train_freq=8, gradient_steps=8)
    out = {
        "name": name,
        "axes": {"algo": ["td3"], "layers": [[32, 32]], "seed": list(range(8))},
        "total_steps": steps,
        "checkpoints": checkpoints,
        "query_mode": "multi_axis",
        "overshoot_penalty": penalty,
        "hyperparams": {"td3": hyper},
        "action_noise": {"td3": {"kind": "normal", "sigma": 0.1}},
        "eval": {"queries": 100},
        "backend": backend,
        "resources": {"workers": 2},
    }
    if scheduler != "none":
        out["tune"] = {"scheduler": scheduler, "grace_period": 1, "reduction_factor": 3, "metric": metric}
    return out


def best_on_test_queries(out: Path) -> tuple[float, float, str]:
    """(validation stl_score, test stl_score, checkpoint) of the best stored checkpoint."""
    con = open_readonly(out)
    try:
        row = con.execute(
            "SELECT e.trial_id, e.checkpoint_step, e.stl_score, t.spec_json FROM evaluations e "
            "JOIN trials t USING (trial_id) WHERE e.test_condition = 'nominal' "
            "ORDER BY e.stl_score DESC, e.trial_id LIMIT 1"
        ).fetchall()[0]
    finally:
        con.close()
    trial_id, step, validation, spec_json = row
    spec = TrialSpec.from_dict({**json.loads(spec_json), "identity": trial_id})
    ctl = checkpoint_controller(out, spec, step)
    test_eval = dataclasses.replace(spec.eval, eval_seed=TEST_SEED)
    test = evaluate_controller(ctl, test_eval, "nominal", spec.model).metrics[S.STL_SCORE]
    return validation, test, f"seed {spec.seed} @ {step}"


def train_cpu_seconds(out: Path) -> float:
    con = open_readonly(out)
    try:
        return float(con.execute("SELECT sum(train_wall_s) FROM trials").fetchall()[0][0] or 0.0)
    finally:
        con.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    parser.add_argument("--quick", action="store_true", help="9,000 steps per trial instead of 27,000")
    parser.add_argument(
        "--overshoot-penalty",
        type=float,
        default=0.0,
        help="the reward's overshoot shaping (0: the paper's reward; grids/paper-level.yaml uses 2)",
    )
    args = parser.parse_args()
    steps, checkpoints = (9_000, 3) if args.quick else (27_000, 9)
    result: dict = {
        "trials": 8,
        "steps_per_trial": steps,
        "checkpoints": checkpoints,
        "overshoot_penalty": args.overshoot_penalty,
    }
    with tempfile.TemporaryDirectory(prefix="qs-prune-", dir="/tmp") as tmp:
        latest, best = "stl_score/nominal", "stl_score_best/nominal"
        runs = {
            "full_sb3": ("sb3", "none", latest),
            "asha_sb3": ("sb3", "asha", latest),
            "asha_sbx": ("sbx", "asha", latest),
            "asha_best_sb3": ("sb3", "asha", best),
            "asha_best_sbx": ("sbx", "asha", best),
        }
        for name, (backend, scheduler, metric) in runs.items():
            out = Path(tmp) / name
            summary = run_sweep(
                parse_grid(
                    grid(name, steps, checkpoints, backend, scheduler, metric, args.overshoot_penalty)
                ),
                out,
                echo=lambda _: None,
            )
            validation, test, where = best_on_test_queries(out)
            result[f"{name}_train_cpu_s"] = round(train_cpu_seconds(out), 1)
            result[f"{name}_stopped"] = summary.stopped
            result[f"{name}_best_validation"] = round(validation, 2)
            result[f"{name}_best_test"] = round(test, 2)
            result[f"{name}_best"] = where
    full = result["full_sb3_train_cpu_s"]
    for name in ("asha_sb3", "asha_sbx", "asha_best_sb3", "asha_best_sbx"):
        fraction = result[f"{name}_train_cpu_s"] / full
        result[f"{name}_cpu_fraction"] = round(fraction, 3)
        result[f"{name}_test_gap_points"] = round(
            result["full_sb3_best_test"] - result[f"{name}_best_test"], 2
        )
        result[f"paper_cpu_hours_{name}"] = round(PAPER_CPU_HOURS * fraction, 1)
    result["paper_cpu_hours_full_sb3"] = PAPER_CPU_HOURS
    report(result, args.json)


if __name__ == "__main__":
    main()
