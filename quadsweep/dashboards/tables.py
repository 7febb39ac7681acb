"""The paper's tables, from the experiment database.

"Best" is :data:`RULE` (:class:`SelectionRule`): among the (trial, checkpoint) evaluations
of a group, those that meet or exceed PID2 on OK rise and OK offset, come within a margin
of its OK overshoot and chatter at most twice as much, under the same test condition; then
the highest STL score (the mean of the three OK columns). When none is admitted, the highest
STL score overall (said in the notes). The paper's own rule (all three OK columns at least
PID2's) admits none of its published best rows, since PID2's OK overshoot is 100.

The paper selected on its test queries; ``test_seed`` re-evaluates the selected checkpoints
(and the PIDs) on fresh queries, so the stored evaluations serve as the validation set and
the reported numbers are not optimistic. Beside the single best checkpoint, the
``seed_spread`` table gives the median, minimum and maximum over seeds of each seed's
selected checkpoint, so that a result that is a seed lottery shows as one.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import statistics
from dataclasses import dataclass, field
from pathlib import Path

from quadsweep.dashboards.statistics import DEFAULT_BOOTSTRAP, Bootstrap, iqm_ci, probability_of_improvement
from quadsweep.env.conditions import Condition, default_severity
from quadsweep.env.params import get_preset
from quadsweep.errors import InputError
from quadsweep.pipeline.evaluate import evaluate_controller
from quadsweep.pipeline.selection import OK, RULE, SelectionRule
from quadsweep.pipeline.selection import num as _num
from quadsweep.pipeline.spec import BASELINES, TrialSpec
from quadsweep.pipeline.trial import checkpoint_controller
from quadsweep.store import schema as S
from quadsweep.store.database import read_rows

SELECTION_RULE = RULE.describe()


@dataclass
class Report:
    tables: dict[str, list[dict]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


def load_rows(out: Path) -> list[dict]:
    """Every evaluation of a completed or running trial, with the trial's parameters (a
    running trial's rows carry ``status = 'running'``)."""
    rows = read_rows(
        out,
        "SELECT t.algo, t.layers, t.obs, t.train_condition, t.seed, t.model, t.spec_json, t.status, e.*, "
        f"f.{S.WORST_ROBUSTNESS} "
        "FROM evaluations e JOIN trials t USING (trial_id) "
        # the lowest robustness any falsification of the checkpoint found (eval.falsify)
        f"LEFT JOIN (SELECT trial_id, checkpoint_step, test_condition, severity, min({S.WORST_ROBUSTNESS}) "
        f"AS {S.WORST_ROBUSTNESS} FROM falsification GROUP BY ALL) f "
        "USING (trial_id, checkpoint_step, test_condition, severity) "
        "WHERE t.status IN ('completed', 'stopped', 'running') "
        "ORDER BY t.algo, t.layers, e.checkpoint_step, e.test_condition, e.severity",
    )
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


def select_best(candidates: list[dict], pid2: dict | None, rule: SelectionRule = RULE) -> tuple[dict, bool]:
    """(best row, whether the rule admits it as meeting PID2)."""
    meeting = [r for r in candidates if rule.admits(r, pid2)]
    best = max(meeting or candidates, key=rule.score)
    return best, bool(meeting)


def _table_row(row: dict, **extra) -> dict:
    out = {
        "controller": controller_name(row),
        "condition": row["test_condition"],
        S.SEVERITY: row[S.SEVERITY],
    }
    out.update({m: row[m] for m in S.TABLE_METRICS})
    out.update({m: row.get(m) for m in (*S.PER_AXIS_METRICS, S.WORST_ROBUSTNESS)})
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


def build_report(
    out: str | Path, test_seed: int | None = None, boot: Bootstrap = DEFAULT_BOOTSTRAP
) -> Report:
    """The paper's tables (those the sweep has data for); ``boot``: the seed statistics'
    confidence intervals (:mod:`quadsweep.dashboards.statistics`)."""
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
                f"{label}: no checkpoint is admitted by the rule under {condition}; "
                "the best by STL score is shown"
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

    # Networks trained under a mixture of conditions: one checkpoint per algorithm, the best
    # by the mean STL score over every condition it was tested under, shown under each.
    mixed = [r for r in networks if r["train_condition"] == "mixture"]
    table = []
    tested = sorted({r["test_condition"] for r in mixed})
    for algo in sorted({r["algo"] for r in mixed}):
        by_checkpoint: dict[tuple, dict[str, dict]] = {}
        for r in mixed:
            if r["algo"] == algo:
                by_checkpoint.setdefault((r["trial_id"], r["checkpoint_step"]), {})[r["test_condition"]] = r
        complete = [rows for rows in by_checkpoint.values() if set(rows) == set(tested)]
        if complete:
            best = max(complete, key=lambda rows: sum(RULE.score(r)[0] for r in rows.values()))
            table += [_table_row(best[c]) for c in tested]
    if table:
        report.notes.append(
            "trained_under_mixture: per algorithm, the checkpoint with the highest mean STL score over "
            f"the conditions it was tested under ({', '.join(tested)})"
        )
    _add(report, "trained_under_mixture", table, "the sweep trained no network under a mixture")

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

    # Each seed's selected checkpoint, per recipe (a trial's spec but its seed), under the
    # condition it was trained for; the spread over seeds follows from these rows.
    table = []
    for condition in ("nominal", "motor_failure", "wind"):
        trained = [
            r for r in networks if r["train_condition"] == condition and r["test_condition"] == condition
        ]
        recipes: dict[str, dict[int, list[dict]]] = {}
        for r in trained:
            recipes.setdefault(recipe_key(r), {}).setdefault(r["seed"], []).append(r)
        for seeds in recipes.values():
            if len(seeds) < 2:
                continue
            for seed in sorted(seeds):
                best, _ = select_best(seeds[seed], idx.pid("pid2", condition))
                table.append(_table_row(best, recipe=recipe_label(best), seed=best["seed"]))
    _add(report, "selected_per_seed", table, "no recipe was trained on more than one seed")

    if test_seed is not None:
        _reevaluate(out, report, everything, test_seed)
    _per_axis(report)
    if table:
        report.tables["seed_spread"] = seed_spread(report.tables["selected_per_seed"], boot)
        if improvements := probability_table(report.tables["selected_per_seed"]):
            report.tables["probability_of_improvement"] = improvements
    return report


def _recipe_spec(row: dict) -> dict:
    spec = json.loads(row["spec_json"])
    for key in ("seed", "identity"):
        spec.pop(key, None)
    return spec


def recipe_key(row: dict) -> str:
    """A trial's spec without its seed: the trials that differ only by seed share it."""
    return json.dumps(_recipe_spec(row), sort_keys=True)


# Training fields a label names when a recipe sets them (their canonical spec omits defaults):
# recipes that differ only in their reward or schedule are otherwise told apart by the hash alone.
LABELLED_FIELDS = (
    ("reward", "reward"),
    ("overshoot_penalty", "overshoot"),
    ("action_rate_penalty", "action rate"),
    ("lr_schedule", "lr"),
)


def recipe_label(row: dict) -> str:
    label = f"{row['algo']} {row['layers']} {row['obs']}"
    if row["train_condition"] != "nominal":
        label += f" trained {row['train_condition']}"
    spec = _recipe_spec(row)
    for key, name in LABELLED_FIELDS:
        value = spec.get(key)
        if value not in (None, 0, "tracking"):
            label += f" {name} {value:g}" if isinstance(value, float) else f" {name} {value}"
    key = json.dumps(spec, sort_keys=True)
    return f"{label} [{hashlib.sha256(key.encode()).hexdigest()[:6]}]"


def seed_spread(selected: list[dict], boot: Bootstrap = DEFAULT_BOOTSTRAP) -> list[dict]:
    """Median, min and max over seeds, column by column, of each recipe's selected
    checkpoints (the paper's spread), then their interquartile mean and its stratified-
    bootstrap confidence interval (rliable, :mod:`quadsweep.dashboards.statistics`)."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for r in selected:
        groups.setdefault((r["recipe"], r["condition"]), []).append(r)
    rows = []
    level = f"{100 * boot.level:g}%"
    for (recipe, condition), members in groups.items():
        columns = {m: [_num(r.get(m)) for r in members] for m in (*S.TABLE_METRICS, S.WORST_ROBUSTNESS)}
        known = {m: v for m, v in columns.items() if all(math.isfinite(x) for x in v)}
        iqm = {m: iqm_ci(v, boot) for m, v in known.items()}
        stats = {
            "median": {m: statistics.median(v) for m, v in known.items()},
            "min": {m: min(v) for m, v in known.items()},
            "max": {m: max(v) for m, v in known.items()},
            "IQM": {m: iqm[m][0] for m in known},
            f"IQM {level} CI low": {m: iqm[m][1] for m in known},
            f"IQM {level} CI high": {m: iqm[m][2] for m in known},
        }
        for stat, values in stats.items():
            row = {"controller": f"{recipe}: {stat} of {len(members)} seeds", "condition": condition}
            row[S.SEVERITY] = members[0][S.SEVERITY]
            row.update({m: float(values.get(m, math.nan)) for m in columns})
            row.update(recipe=recipe, statistic=stat, seeds=len(members))
            rows.append(row)
    return rows


def probability_table(selected: list[dict]) -> list[dict]:
    """P(A > B) per OK column (and STL score), for every ordered pair of recipes selected on
    the same seeds under the same condition: that a seed of A scores above a seed of B."""
    groups: dict[tuple[str, str], dict[int, dict]] = {}
    for r in selected:
        groups.setdefault((r["condition"], r["recipe"]), {})[r["seed"]] = r
    rows = []
    for (condition, a), seeds_a in groups.items():
        for (other, b), seeds_b in groups.items():
            if other != condition or a == b or set(seeds_a) != set(seeds_b):
                continue
            row = {"controller": f"P({a} > {b}), {len(seeds_a)} seeds", "condition": condition}
            row[S.SEVERITY] = next(iter(seeds_a.values()))[S.SEVERITY]
            for m in (*OK, S.STL_SCORE):
                row[m] = probability_of_improvement(
                    [_num(r.get(m)) for r in seeds_a.values()], [_num(r.get(m)) for r in seeds_b.values()]
                )
            row.update(recipe=a, other=b)
            rows.append(row)
    return rows


PER_AXIS_SOURCES = (
    "pids_and_best_networks",
    "robustness",
    "trained_under_motor_failure",
    "trained_under_wind",
    "trained_under_mixture",
)


def _per_axis(report: Report) -> None:
    """The OK columns of each axis, and what the physics left (thrust and motor 1 at their
    caps), for every PID and selected network of the main tables: where a controller's OK
    offset under failure stops, and whether every controller stops there alike."""
    seen, table = set(), []
    for name in PER_AXIS_SOURCES:
        for row in report.tables.get(name, []):
            key = (row["trial_id"], row["checkpoint_step"], row["condition"], row[S.SEVERITY])
            if key not in seen:
                seen.add(key)
                table.append(row)
    if table:
        report.tables["per_axis"] = table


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
                spec = TrialSpec.from_stored(json.loads(source["spec_json"]))
                ev = dataclasses.replace(spec.eval, eval_seed=seed)
                ctl = checkpoint_controller(out, spec, row["checkpoint_step"])
                cond = Condition(row["condition"], None if row["condition"] == "nominal" else row[S.SEVERITY])
                cache[key] = evaluate_controller(ctl, ev, cond, spec.model).metrics
            row.update({m: cache[key][m] for m in (*S.TABLE_METRICS, *S.PER_AXIS_METRICS)})
    report.notes.append(f"selected on the stored evaluations; numbers re-evaluated on test seed {seed}")
