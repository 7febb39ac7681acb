"""The report's tables, from the experiment database: one function per table over
:class:`Evaluations`, the database's rows indexed for every look-up a table makes.

"Best" is :data:`RULE` (:class:`SelectionRule`): among the (trial, checkpoint) evaluations
of a group, those that meet or exceed PID2 on OK rise and OK offset, come within a margin
of its OK overshoot and chatter at most twice as much, under the same test condition; then
the highest STL score (the mean of the three OK columns). When none is admitted, the highest
STL score overall (said in the notes). The paper's own rule (all three OK columns at least
PID2's) admits none of its published best rows, since PID2's OK overshoot is 100.

The paper selected on its test queries; ``test_seed`` re-evaluates the selected checkpoints
(and the PIDs) on fresh queries (:mod:`quadsweep.pipeline.heldout`), so the stored
evaluations serve as the validation set and the reported numbers are not optimistic. Beside
the single best checkpoint, the ``seed_spread`` table gives the median, minimum and maximum
over seeds of each seed's selected checkpoint, so that a result that is a seed lottery shows
as one.
"""

from __future__ import annotations

import json
import math
import statistics
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from quadsweep.dashboards.recipes import recipe_key, recipe_label
from quadsweep.dashboards.statistics import DEFAULT_BOOTSTRAP, Bootstrap, iqm_cis, probability_of_improvement
from quadsweep.env.conditions import default_severity
from quadsweep.env.params import get_preset
from quadsweep.errors import InputError
from quadsweep.pipeline.selection import OK, RULE, SelectionRule
from quadsweep.pipeline.selection import num as _num
from quadsweep.pipeline.spec import BASELINES, TrialSpec
from quadsweep.store import schema as S
from quadsweep.store.database import read_rows

SELECTION_RULE = RULE.describe()
PERTURBATIONS = ("motor_failure", "wind")


@dataclass
class Report:
    tables: dict[str, list[dict]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    titles: dict[str, str] = field(default_factory=dict)  # a table's title, where not the report's own


def load_rows(out: Path) -> list[dict]:
    """Every evaluation of a completed, stopped or running trial, with the trial's parameters
    (a running trial's rows carry ``status = 'running'``)."""
    rows = read_rows(
        out,
        "SELECT t.algo, t.layers, t.n_layers, t.width, t.obs, t.train_condition, t.seed, t.model, "
        "t.spec_json, t.status, t.resume_note, e.*, "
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


class Evaluations:
    """The database's evaluation rows, indexed once for the tables' look-ups (a look-up per
    seed or per checkpoint scanned every row before: quadratic in a seed study)."""

    def __init__(self, rows: list[dict]):
        self.all = rows
        self.rows = [r for r in rows if at_default_severity(r)]
        self.networks = [r for r in self.rows if r["algo"] not in BASELINES]
        self.algos = sorted({r["algo"] for r in self.networks})
        self._pid: dict[tuple[str, str], dict] = {}
        self._checkpoint: dict[tuple[str, int, str], dict] = {}
        self._severities: dict[tuple[str, int, str], list[dict]] = defaultdict(list)
        for r in self.rows:
            self._checkpoint.setdefault((r["trial_id"], r["checkpoint_step"], r["test_condition"]), r)
            if r["algo"] in BASELINES:
                self._pid.setdefault((r["algo"], r["test_condition"]), r)
        for r in rows:
            self._severities[(r["trial_id"], r["checkpoint_step"], r["test_condition"])].append(r)
        self.pids = [p for p in ("pid2", "pid1") if any(k[0] == p for k in self._pid)]

    def pid(self, name: str, condition: str) -> dict | None:
        return self._pid.get((name, condition))

    def same_checkpoint(self, row: dict, condition: str) -> dict | None:
        return self._checkpoint.get((row["trial_id"], row["checkpoint_step"], condition))

    def severity_curve(self, row: dict, condition: str) -> list[dict]:
        found = self._severities.get((row["trial_id"], row["checkpoint_step"], condition), [])
        return sorted(found, key=lambda e: e[S.SEVERITY])

    def trained(self, condition: str, tested: str | None = None, **where) -> list[dict]:
        """The networks trained under ``condition``, tested under ``tested`` (default: the
        same), whose other fields equal ``where``."""
        tested = tested or condition
        return [
            r
            for r in self.networks
            if r["train_condition"] == condition
            and r["test_condition"] == tested
            and all(r[k] == v for k, v in where.items())
        ]


def controller_name(row: dict) -> str:
    if row["algo"] in BASELINES:
        return row["algo"]
    marks = " (running)" if row.get("status") == "running" else ""
    if row.get("resume_note"):  # its figures may not be an uninterrupted run's: said in the notes
        marks += " (resumed*)"
    name = f"{row['algo']} {row['layers']} {row['obs']} seed {row['seed']} @ {row['checkpoint_step']}"
    return name + marks


def select_best(candidates: list[dict], pid2: dict | None, rule: SelectionRule = RULE) -> tuple[dict, bool]:
    """(best row, whether the rule admits it as meeting PID2)."""
    meeting = [r for r in candidates if rule.admits(r, pid2)]
    best = max(meeting or candidates, key=rule.score)
    return best, bool(meeting)


def table_row(row: dict, **extra) -> dict:
    """A report row: the controller, the condition, the paper's columns and the rest."""
    out = {
        "controller": controller_name(row),
        "condition": row["test_condition"],
        S.SEVERITY: row[S.SEVERITY],
    }
    out.update({m: row[m] for m in S.TABLE_METRICS})
    out.update({m: row.get(m) for m in (*S.PER_AXIS_METRICS, S.WORST_ROBUSTNESS)})
    out.update(trial_id=row["trial_id"], checkpoint_step=row["checkpoint_step"], **extra)
    return out


def best_of(ev: Evaluations, report: Report, group: list[dict], condition: str, label: str) -> dict | None:
    """The rule's best of ``group`` under ``condition`` (a note says when none is admitted)."""
    candidates = [r for r in group if r["test_condition"] == condition]
    if not candidates:
        return None
    best, meets = select_best(candidates, ev.pid("pid2", condition))
    if not meets:
        report.notes.append(
            f"{label}: no checkpoint is admitted by the rule under {condition}; "
            "the best by STL score is shown"
        )
    return best


def nominal_best(ev: Evaluations, report: Report) -> dict[str, dict]:
    """Each algorithm's best nominal-trained checkpoint, under nominal."""
    found = {}
    for algo in ev.algos:
        if best := best_of(ev, report, ev.trained("nominal", algo=algo), "nominal", algo):
            found[algo] = best
    return found


def pids_and_best_networks(ev: Evaluations, report: Report, best: dict[str, dict]) -> list[dict]:
    """The PIDs and the best network per algorithm, nominal (the paper's first table)."""
    return [table_row(p) for name in ev.pids if (p := ev.pid(name, "nominal"))] + [
        table_row(b) for b in best.values()
    ]


def observation_sets(ev: Evaluations, report: Report) -> list[dict]:
    """Per algorithm and observation set, the best nominal-trained checkpoint."""
    obs_sets = sorted({r["obs"] for r in ev.networks if r["train_condition"] == "nominal"})
    if len(obs_sets) < 2:
        return []
    rows = []
    for algo in ev.algos:
        for obs in obs_sets:
            group = ev.trained("nominal", algo=algo, obs=obs)
            if best := best_of(ev, report, group, "nominal", f"{algo} / {obs}"):
                rows.append(table_row(best, obs=obs))
    return rows


def robustness(ev: Evaluations, report: Report, best: dict[str, dict]) -> list[dict]:
    """The nominal-trained best networks and the PIDs under each perturbation."""
    rows = []
    for condition in ("wind", "motor_failure"):
        rows += [table_row(same) for b in best.values() if (same := ev.same_checkpoint(b, condition))]
        rows += [table_row(p) for name in ev.pids if (p := ev.pid(name, condition))]
    return rows


def trained_under(ev: Evaluations, report: Report, condition: str) -> list[dict]:
    """Per algorithm, the best network trained under ``condition``, tested under it and nominal."""
    rows = []
    trained = ev.trained(condition)
    for algo in sorted({r["algo"] for r in trained}):
        group = [r for r in trained if r["algo"] == algo]
        if best := best_of(ev, report, group, condition, f"{algo} trained {condition}"):
            rows.append(table_row(best))
            if nominal := ev.same_checkpoint(best, "nominal"):
                rows.append(table_row(nominal))
    return rows


def trained_under_mixture(ev: Evaluations, report: Report) -> list[dict]:
    """Per algorithm, the mixture-trained checkpoint with the highest mean STL score over
    every condition it was tested under, shown under each."""
    mixed = [r for r in ev.networks if r["train_condition"] == "mixture"]
    tested = sorted({r["test_condition"] for r in mixed})
    rows = []
    for algo in sorted({r["algo"] for r in mixed}):
        by_checkpoint: dict[tuple, dict[str, dict]] = {}
        for r in mixed:
            if r["algo"] == algo:
                by_checkpoint.setdefault((r["trial_id"], r["checkpoint_step"]), {})[r["test_condition"]] = r
        complete = [found for found in by_checkpoint.values() if set(found) == set(tested)]
        if complete:
            best = max(complete, key=lambda found: sum(RULE.score(r)[0] for r in found.values()))
            rows += [table_row(best[c]) for c in tested]
    if rows:
        report.notes.append(
            "trained_under_mixture: per algorithm, the checkpoint with the highest mean STL score over "
            f"the conditions it was tested under ({', '.join(tested)})"
        )
    return rows


def severity_curves(ev: Evaluations, report: Report, best: dict[str, dict]) -> list[dict]:
    """The PIDs and the nominal best networks at every tested severity."""
    rows = []
    for condition in PERTURBATIONS:
        sources = [p for name in ev.pids if (p := ev.pid(name, "nominal"))] + list(best.values())
        curves = [ev.severity_curve(r, condition) for r in sources]
        if any(len(c) > 1 for c in curves):
            rows += [table_row(e) for c in curves for e in c]
    return rows


def selected_per_seed(ev: Evaluations, report: Report) -> list[dict]:
    """Each seed's selected checkpoint, per recipe (a trial's spec but its seed) with at least
    two seeds, under the condition it was trained for; the spread over seeds follows."""
    rows = []
    for condition in ("nominal", *PERTURBATIONS):
        recipes: dict[str, dict[int, list[dict]]] = {}
        for r in ev.trained(condition):
            recipes.setdefault(recipe_key(r), {}).setdefault(r["seed"], []).append(r)
        pid2 = ev.pid("pid2", condition)
        for seeds in recipes.values():
            if len(seeds) < 2:
                continue
            for seed in sorted(seeds):
                best, _ = select_best(seeds[seed], pid2)
                rows.append(table_row(best, recipe=recipe_label(best), seed=best["seed"]))
    return rows


PER_AXIS_SOURCES = (
    "pids_and_best_networks",
    "robustness",
    "trained_under_motor_failure",
    "trained_under_wind",
    "trained_under_mixture",
)


def per_axis(report: Report) -> list[dict]:
    """The OK columns of each axis, and what the physics left (thrust and motor 1 at their
    caps), for every PID and selected network of the main tables: where a controller's OK
    offset under failure stops, and whether every controller stops there alike."""
    seen, rows = set(), []
    for name in PER_AXIS_SOURCES:
        for row in report.tables.get(name, []):
            key = (row["trial_id"], row["checkpoint_step"], row["condition"], row[S.SEVERITY])
            if key not in seen:
                seen.add(key)
                rows.append(row)
    return rows


def build_report(
    out: str | Path, test_seed: int | None = None, boot: Bootstrap = DEFAULT_BOOTSTRAP
) -> Report:
    """The report's tables (those the sweep has data for); ``boot``: the seed statistics'
    confidence intervals (:mod:`quadsweep.dashboards.statistics`)."""
    out = Path(out)
    ev = Evaluations(load_rows(out))
    report = Report(notes=[SELECTION_RULE])
    best = nominal_best(ev, report)
    add(report, "pids_and_best_networks", pids_and_best_networks(ev, report, best), "no nominal evaluations")
    if len({r["obs"] for r in ev.networks if r["train_condition"] == "nominal"}) > 1:
        add(report, "observation_sets", observation_sets(ev, report), "no nominal evaluations")
    else:
        report.notes.append("observation_sets omitted: the sweep trained a single observation set")
    add(report, "robustness", robustness(ev, report, best), "no evaluations under wind or motor failure")
    for condition in PERTURBATIONS:
        rows = trained_under(ev, report, condition)
        add(report, f"trained_under_{condition}", rows, f"the sweep trained no network under {condition}")
    add(report, "trained_under_mixture", trained_under_mixture(ev, report), "the sweep trained no mixture")
    add(report, "severity_curves", severity_curves(ev, report, best), "no condition at several severities")
    selected = selected_per_seed(ev, report)
    add(report, "selected_per_seed", selected, "no recipe was trained on more than one seed")
    if test_seed is not None:
        reevaluate(out, report, ev, test_seed)
    if rows := per_axis(report):
        report.tables["per_axis"] = rows
    resumed = sorted({(r["trial_id"], r["resume_note"]) for r in ev.networks if r.get("resume_note")})
    for trial_id, note in resumed:
        report.notes.append(f"(resumed*) trial {trial_id}: {note}")
    if selected:
        report.tables["seed_spread"] = seed_spread(report.tables["selected_per_seed"], boot)
        if improvements := probability_table(report.tables["selected_per_seed"]):
            report.tables["probability_of_improvement"] = improvements
    return report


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
        iqm = iqm_cis(known, boot)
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


def add(report: Report, name: str, rows: list[dict], why: str) -> None:
    if rows:
        report.tables[name] = rows
    else:
        report.notes.append(f"{name} omitted: {why}")


def stored_spec(row: dict) -> TrialSpec:
    """The spec of the trial a database row belongs to, under the id it was stored with."""
    return TrialSpec.from_stored({**json.loads(row["spec_json"]), "identity": row["trial_id"]})


def reevaluate(
    out: Path,
    report: Report,
    ev: Evaluations,
    seed: int,
    judge: Callable[..., dict] | None = None,
) -> None:
    """Replace every row's numbers by its checkpoint's evaluation on the test queries of
    ``seed`` (:func:`quadsweep.pipeline.heldout.heldout_metrics`, kept after the first)."""
    if judge is None:
        from quadsweep.pipeline.heldout import heldout_metrics as judge
    sources = {r["trial_id"]: r for r in ev.all}
    for rows in report.tables.values():
        for row in rows:
            source = sources.get(row.get("trial_id"))
            if source is None:  # a published row, or a statistic
                continue
            spec = stored_spec(source)
            metrics = judge(out, spec, row["checkpoint_step"], row["condition"], row[S.SEVERITY], seed)
            row.update({m: metrics[m] for m in (*S.TABLE_METRICS, *S.PER_AXIS_METRICS)})
    report.notes.append(f"selected on the stored evaluations; numbers re-evaluated on test seed {seed}")
