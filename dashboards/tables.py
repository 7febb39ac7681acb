"""The paper's tables, from the experiment database.

"Best" follows the paper: among the (trial, checkpoint) evaluations of a group, the
networks that meet or exceed PID2 on the three OK columns (under the same test condition),
then the highest OK rise; when none does, the highest OK rise overall (said in the notes).
The paper selected on its test queries; ``test_seed`` re-evaluates the selected checkpoints
(and the PIDs) on fresh queries, so the stored evaluations serve as the validation set and
the reported numbers are not optimistic.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from env.conditions import Condition, default_severity
from env.params import get_preset
from pipelines import schema as S
from pipelines.database import open_readonly
from pipelines.errors import InputError
from pipelines.evaluate import controller_for, evaluate_controller
from pipelines.spec import BASELINES, TrialSpec
from pipelines.trial import trial_paths

OK = (S.OK_RISE, S.OK_OFFSET, S.OK_OVERSHOOT)
SELECTION_RULE = (
    "best network: the checkpoints that meet or exceed PID2 on OK rise, OK offset and OK "
    "overshoot under the same test condition, then the highest OK rise (the paper's rule)"
)


@dataclass
class Report:
    tables: dict[str, list[dict]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


def load_rows(out: Path) -> list[dict]:
    """Every evaluation of a completed or running trial, with the trial's parameters (a
    running trial's rows carry ``status = 'running'``)."""
    con = open_readonly(out)
    try:
        rel = con.execute(
            "SELECT t.algo, t.layers, t.obs, t.train_condition, t.seed, t.model, t.spec_json, t.status, e.* "
            "FROM evaluations e JOIN trials t USING (trial_id) "
            "WHERE t.status IN ('completed', 'stopped', 'running') "
            "ORDER BY t.algo, t.layers, e.checkpoint_step, e.test_condition, e.severity"
        )
        names = [d[0] for d in rel.description]
        rows = [dict(zip(names, r, strict=True)) for r in rel.fetchall()]
    finally:
        con.close()
    if not rows:
        raise InputError(f"{out}: the experiment database has no evaluations yet")
    return rows


def at_default_severity(row: dict) -> bool:
    """Whether an evaluation is at its model's default severity (the paper's one point)."""
    return row[S.SEVERITY] == default_severity(row["test_condition"], get_preset(row["model"]))


def controller_name(row: dict) -> str:
    if row["algo"] in BASELINES:
        return row["algo"]
    running = " (running)" if row.get("status") == "running" else ""
    return (
        f"{row['algo']} {row['layers']} {row['obs']} seed {row['seed']} @ {row['checkpoint_step']}{running}"
    )


def _meets(row: dict, ref: dict | None) -> bool:
    return ref is not None and all(_num(row[k]) >= _num(ref[k]) for k in OK)


def _num(v) -> float:
    return -math.inf if v is None or (isinstance(v, float) and math.isnan(v)) else float(v)


def select_best(candidates: list[dict], pid2: dict | None) -> tuple[dict, bool]:
    """(best row, whether it meets PID2 on the three OK columns)."""
    meeting = [r for r in candidates if _meets(r, pid2)]
    pool = meeting or candidates
    best = max(pool, key=lambda r: (_num(r[S.OK_RISE]), _num(r[S.STL_SCORE])))
    return best, bool(meeting)


def _table_row(row: dict, **extra) -> dict:
    out = {
        "controller": controller_name(row),
        "condition": row["test_condition"],
        S.SEVERITY: row[S.SEVERITY],
    }
    out.update({m: row[m] for m in S.METRICS})
    out.update(trial_id=row["trial_id"], checkpoint_step=row["checkpoint_step"], **extra)
    return out


class _Index:
    def __init__(self, rows: list[dict]):
        self.rows = rows

    def where(self, **kw) -> list[dict]:
        return [r for r in self.rows if all(r[k] == v for k, v in kw.items())]

    def pid(self, name: str, condition: str) -> dict | None:
        found = self.where(algo=name, test_condition=condition)
        return found[0] if found else None

    def same_checkpoint(self, row: dict, condition: str) -> dict | None:
        found = self.where(
            trial_id=row["trial_id"], checkpoint_step=row["checkpoint_step"], test_condition=condition
        )
        return found[0] if found else None


def build_report(out: str | Path, test_seed: int | None = None) -> Report:
    """The paper's tables (those the sweep has data for)."""
    out = Path(out)
    all_rows = load_rows(out)
    idx = _Index([r for r in all_rows if at_default_severity(r)])
    report = Report(notes=[SELECTION_RULE])
    networks = [r for r in idx.rows if r["algo"] not in BASELINES]
    algos = sorted({r["algo"] for r in networks})
    pids = [p for p in ("pid2", "pid1") if idx.where(algo=p)]

    def best_of(group: list[dict], condition: str, label: str) -> dict | None:
        candidates = [r for r in group if r["test_condition"] == condition]
        if not candidates:
            return None
        best, meets = select_best(candidates, idx.pid("pid2", condition))
        if not meets:
            report.notes.append(
                f"{label}: no checkpoint meets PID2 on all three OK columns "
                f"under {condition}; the best by OK rise is shown"
            )
        return best

    # PIDs and the best network per algorithm, nominal.
    table = [_table_row(p) for name in pids if (p := idx.pid(name, "nominal"))]
    nominal_best = {}
    for algo in algos:
        best = best_of(
            [r for r in networks if r["algo"] == algo and r["train_condition"] == "nominal"], "nominal", algo
        )
        if best:
            nominal_best[algo] = best
            table.append(_table_row(best))
    _add(report, "pids_and_best_networks", table, "no nominal evaluations of PIDs or networks")

    # Influence of the observation set.
    obs_sets = sorted({r["obs"] for r in networks if r["train_condition"] == "nominal"})
    if len(obs_sets) > 1:
        table = []
        for algo in algos:
            for obs in obs_sets:
                group = [
                    r
                    for r in networks
                    if r["algo"] == algo and r["obs"] == obs and r["train_condition"] == "nominal"
                ]
                if best := best_of(group, "nominal", f"{algo} / {obs}"):
                    table.append(_table_row(best, obs=obs))
        _add(report, "observation_sets", table, "no nominal evaluations")
    else:
        report.notes.append("observation_sets omitted: the sweep trained a single observation set")

    # Robustness: the nominal-trained best networks and the PIDs under perturbations.
    table = []
    for condition in ("wind", "motor_failure"):
        for best in nominal_best.values():
            if same := idx.same_checkpoint(best, condition):
                table.append(_table_row(same))
        table += [_table_row(p) for name in pids if (p := idx.pid(name, condition))]
    _add(report, "robustness", table, "no evaluations under wind or motor failure")

    # Networks trained under a perturbation, tested under it and nominal.
    for condition in ("motor_failure", "wind"):
        trained = [r for r in networks if r["train_condition"] == condition]
        table = []
        for algo in sorted({r["algo"] for r in trained}):
            best = best_of(
                [r for r in trained if r["algo"] == algo], condition, f"{algo} trained {condition}"
            )
            if best:
                table.append(_table_row(best))
                if nominal := idx.same_checkpoint(best, "nominal"):
                    table.append(_table_row(nominal))
        _add(report, f"trained_under_{condition}", table, f"the sweep trained no network under {condition}")

    # Robustness curves: the PIDs and the nominal best networks at every tested severity.
    everything = _Index(all_rows)
    table = []
    for condition in ("motor_failure", "wind"):
        sources = [idx.pid(name, "nominal") for name in pids] + list(nominal_best.values())
        curves = [
            sorted(
                everything.where(
                    trial_id=r["trial_id"], checkpoint_step=r["checkpoint_step"], test_condition=condition
                ),
                key=lambda e: e[S.SEVERITY],
            )
            for r in sources
            if r is not None
        ]
        if any(len(c) > 1 for c in curves):
            table += [_table_row(e) for c in curves for e in c]
    _add(report, "severity_curves", table, "no condition was tested at more than one severity")

    if test_seed is not None:
        _reevaluate(out, report, everything, test_seed)
    return report


def _add(report: Report, name: str, rows: list[dict], why: str) -> None:
    if rows:
        report.tables[name] = rows
    else:
        report.notes.append(f"{name} omitted: {why}")


def _reevaluate(out: Path, report: Report, idx: _Index, seed: int) -> None:
    """Replace every row's numbers by an evaluation of the same checkpoint on fresh queries."""
    cache: dict[tuple, dict] = {}
    for rows in report.tables.values():
        for row in rows:
            key = (row["trial_id"], row["checkpoint_step"], row["condition"], row[S.SEVERITY])
            if key not in cache:
                source = next(r for r in idx.rows if r["trial_id"] == row["trial_id"])
                spec = TrialSpec.from_dict(json.loads(source["spec_json"]))
                ev = dataclasses.replace(spec.eval, eval_seed=seed)
                if spec.is_baseline:
                    ctl = controller_for(spec.algo)
                else:
                    _, ckpt = trial_paths(out, spec)
                    ctl = controller_for(
                        str(ckpt / f"step_{row['checkpoint_step']}.zip"), spec.obs, spec.train_condition
                    )
                cond = Condition(row["condition"], None if row["condition"] == "nominal" else row[S.SEVERITY])
                cache[key] = evaluate_controller(ctl, ev, cond, spec.model).metrics
            row.update({m: cache[key][m] for m in S.METRICS})
    report.notes.append(f"selected on the stored evaluations; numbers re-evaluated on test seed {seed}")
