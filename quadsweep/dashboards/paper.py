"""``sweep report --paper``: the paper's own tables and figures, keyed by its labels, each row
beside the figures the paper published for it.

| key | ours (the caption is the paper's, :data:`CAPTIONS`) |
|---|---|
| ``pidnnnominal`` | the PIDs and each algorithm's best nominal-trained network |
| ``perfsaciterations`` | every checkpoint of SAC 32x32 err3 trained nominal |
| ``influencedim`` | each algorithm's best per observation set |
| ``architectures_iterations`` | SAC err3's OK rise per architecture and checkpoint (a figure) |
| ``robustnonnominal`` | the nominal-trained best networks and the PIDs, under wind and failure |
| ``failnonnomnonnom``, ``failnonnomnom`` | per algorithm, trained under motor failure: under it, nominal |
| ``windnonnomnonnom``, ``windnonnomnom`` | per algorithm, trained under wind: under it, nominal |
| ``architectures`` | algorithm x depth x width x observation set: the best OK sum (a heat map) |

Every learned row is selected by the report's rule on the stored (validation) evaluations
and stated on fresh test queries (``test_seed``, :mod:`quadsweep.pipeline.heldout`); the
curves against training steps are every checkpoint's stored evaluation, selected from
nothing. A published row follows each row the paper gives one for (``source: published``);
a table the paper gives no figures for says so, and a table whose trials the sweep lacks is
left out with one line saying why.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from quadsweep.dashboards.published import published
from quadsweep.dashboards.tables import (
    SELECTION_RULE,
    Evaluations,
    Report,
    best_of,
    load_rows,
    nominal_best,
    reevaluate,
    select_best,
    table_row,
)
from quadsweep.store import schema as S

CAPTIONS = {
    "pidnnnominal": "PIDs and overall best networks performance",
    "perfsaciterations": (
        "Performance of SAC 32x32 on dim 3 observation space w.r.t. the number of iterations"
    ),
    "influencedim": "Influence of the observable space dimension",
    "architectures_iterations": (
        "OK rising t. for the best SAC network w.r.t. training iterations, per architecture"
    ),
    "robustnonnominal": "Robustness of the best networks and PIDs under wind gusts and motor failure",
    "failnonnomnonnom": "Best networks trained for motor failures, tested under potential motor failures",
    "failnonnomnom": "Best networks trained with potential motor failures, tested in nominal situations",
    "windnonnomnonnom": (
        "Best networks trained for wind gusts conditions, tested under wind gusts conditions"
    ),
    "windnonnomnom": "Best networks trained for wind gusts conditions, tested in nominal conditions",
    "architectures": "Best OK sum per algorithm, depth, width and observation set (the whole grid)",
}
PAPER_LABELS = tuple(CAPTIONS)
# The paper's SAC 32x32 on the 3-dimensional observation set (its convergence table).
ITERATION_TRIAL = {"algo": "sac", "layers": "32x32", "obs": "err3"}
OK_SUM = "ok_sum"


def _published_rows(label: str, matches: Callable[[dict], bool], condition: str) -> list[dict]:
    """The paper's rows of a table that ``matches`` selects, as report rows."""
    rows = []
    for pub in published()["tables"].get(label, []):
        if matches(pub):
            row = {"controller": f"{pub['controller']} (published)", "condition": condition, S.SEVERITY: None}
            row.update({m: pub.get(m) for m in S.TABLE_METRICS if m in pub})
            row.update(source="published", obs=pub.get("obs"))
            rows.append(row)
    return rows


def _ours(row: dict, **extra) -> dict:
    return table_row(row, source="ours", **extra)


def _with_published(label: str, rows: list[tuple[dict, Callable[[dict], bool]]]) -> list[dict]:
    """Our rows, each followed by the paper's row(s) that ``matches`` picks for it."""
    out = []
    for ours, matches in rows:
        out.append(ours)
        out += _published_rows(label, matches, ours["condition"])
    return out


def pidnnnominal(ev: Evaluations, report: Report, best: dict[str, dict]) -> list[dict]:
    rows = [(_ours(p), _is(pid, "nominal")) for pid in ev.pids if (p := ev.pid(pid, "nominal"))]
    rows += [(_ours(b), _is(algo, "nominal")) for algo, b in best.items()]
    return _with_published("pidnnnominal", rows)


def _is(controller: str, tested: str, obs: str | None = None) -> Callable[[dict], bool]:
    def matches(pub: dict) -> bool:
        return (
            pub["controller"] == controller
            and pub.get("tested_under", "nominal") == tested
            and (obs is None or pub.get("obs") == obs)
        )

    return matches


def perfsaciterations(ev: Evaluations, report: Report) -> list[dict]:
    """Every checkpoint of SAC 32x32 err3 trained nominal, under nominal (its first seed)."""
    group = [r for r in ev.trained("nominal") if all(r[k] == v for k, v in ITERATION_TRIAL.items())]
    if not group:
        return []
    seed = min(r["seed"] for r in group)
    rows = sorted((r for r in group if r["seed"] == seed), key=lambda r: r["checkpoint_step"])
    return [_ours(r, step=r["checkpoint_step"]) for r in rows]


def influencedim(ev: Evaluations, report: Report) -> list[dict]:
    rows = []
    obs_sets = sorted({r["obs"] for r in ev.networks if r["train_condition"] == "nominal"})
    for algo in ev.algos:
        for obs in obs_sets:
            group = ev.trained("nominal", algo=algo, obs=obs)
            if best := best_of(ev, report, group, "nominal", f"{algo} / {obs}"):
                rows.append((_ours(best, obs=obs), _is(algo, "nominal", obs)))
    return _with_published("influencedim", rows)


def architectures_iterations(ev: Evaluations, report: Report) -> list[dict]:
    """SAC err3 trained nominal: each architecture's OK rise (and the rest) at every checkpoint."""
    group = ev.trained("nominal", algo="sac", obs="err3")
    return [
        _ours(r, step=r["checkpoint_step"], architecture=r["layers"])
        for r in sorted(group, key=lambda r: (r["n_layers"], r["width"], r["seed"], r["checkpoint_step"]))
    ]


def robustnonnominal(ev: Evaluations, report: Report, best: dict[str, dict]) -> list[dict]:
    rows = []
    for condition in ("wind", "motor_failure"):
        for algo, b in best.items():
            if same := ev.same_checkpoint(b, condition):
                rows.append((_ours(same), _is(algo, condition)))
        rows += [(_ours(p), _is(pid, condition)) for pid in ev.pids if (p := ev.pid(pid, condition))]
    return _with_published("robustnonnominal", rows)


def trained_for(ev: Evaluations, report: Report, condition: str) -> tuple[list[dict], list[dict]]:
    """Per algorithm, the best network trained under ``condition``: (tested under it, tested
    nominal), each with the PIDs under the same condition."""
    under, nominal = [], []
    trained = ev.trained(condition)
    for algo in sorted({r["algo"] for r in trained}):
        group = [r for r in trained if r["algo"] == algo]
        if best := best_of(ev, report, group, condition, f"{algo} trained {condition}"):
            under.append((_ours(best), _is(algo, condition)))
            if same := ev.same_checkpoint(best, "nominal"):
                nominal.append((_ours(same), _is(algo, "nominal")))
    label = {"motor_failure": "fail", "wind": "wind"}[condition]
    return (
        _with_published(f"{label}nonnomnonnom", under),
        _with_published(f"{label}nonnomnom", nominal),
    )


def architectures(ev: Evaluations, report: Report) -> list[dict]:
    """Every (algorithm, depth, width, observation set) trained nominal: its best checkpoint
    by the rule under nominal, with its OK sum: the grid at a glance."""
    cells: dict[tuple, list[dict]] = {}
    for r in ev.trained("nominal"):
        cells.setdefault((r["algo"], r["obs"], r["n_layers"], r["width"], r["layers"]), []).append(r)
    pid2 = ev.pid("pid2", "nominal")
    rows = []
    for (_, obs, depth, width, layers), group in sorted(cells.items()):
        best, _ = select_best(group, pid2)
        rows.append(_ours(best, algo=best["algo"], obs=obs, depth=depth, width=width, architecture=layers))
    return rows


def with_ok_sum(rows: list[dict]) -> list[dict]:
    for r in rows:
        oks = [r.get(m) for m in (S.OK_RISE, S.OK_OFFSET, S.OK_OVERSHOOT)]
        r[OK_SUM] = sum(oks) if all(isinstance(v, int | float) for v in oks) else None
    return rows


def build_paper(out: str | Path, test_seed: int | None = 1000, judge: Callable | None = None) -> Report:
    """The paper's tables from one sweep's database (those it has trials for)."""
    out = Path(out)
    ev = Evaluations(load_rows(out))
    report = Report(notes=[SELECTION_RULE], titles=dict(CAPTIONS))
    best = nominal_best(ev, report)
    why = {
        "pidnnnominal": "the sweep has no nominal evaluation of a PID or a nominal-trained network",
        "perfsaciterations": "the sweep has no SAC 32x32 err3 trial trained nominal",
        "influencedim": "the sweep trained a single observation set",
        "architectures_iterations": "the sweep has no SAC err3 trial trained nominal",
        "robustnonnominal": "the sweep tested no best network or PID under wind or motor failure",
        "failnonnomnonnom": "the sweep trained no network under motor failure",
        "failnonnomnom": "the sweep tested no failure-trained network nominal",
        "windnonnomnonnom": "the sweep trained no network under wind",
        "windnonnomnom": "the sweep tested no wind-trained network nominal",
        "architectures": "the sweep trained no network nominal",
    }
    tables = {"pidnnnominal": pidnnnominal(ev, report, best)}
    tables["perfsaciterations"] = perfsaciterations(ev, report)
    nominal_sets = {r["obs"] for r in ev.networks if r["train_condition"] == "nominal"}
    tables["influencedim"] = influencedim(ev, report) if len(nominal_sets) > 1 else []
    tables["architectures_iterations"] = architectures_iterations(ev, report)
    tables["robustnonnominal"] = robustnonnominal(ev, report, best)
    tables["failnonnomnonnom"], tables["failnonnomnom"] = trained_for(ev, report, "motor_failure")
    tables["windnonnomnonnom"], tables["windnonnomnom"] = trained_for(ev, report, "wind")
    tables["architectures"] = architectures(ev, report)
    for label in PAPER_LABELS:
        if any(r.get("source") == "ours" for r in tables[label]):
            report.tables[label] = tables[label]
        else:
            report.notes.append(f"{label} omitted: {why[label]}")
    given = published()
    for label in report.tables:
        if label in given["not_given"]:
            report.notes.append(f"{label}: the paper gives no figures for it ({given['not_given'][label]})")
        elif label in given.get("partial", {}):
            report.notes.append(f"{label}: the paper gives {given['partial'][label]}")
        elif label == "architectures":
            report.notes.append("architectures: the paper answered this in a HiPlot session, with no table")
    if test_seed is not None:
        curves = {
            lab: report.tables.pop(lab)
            for lab in ("perfsaciterations", "architectures_iterations")
            if lab in report.tables
        }
        reevaluate(out, report, ev, test_seed, judge)
        report.tables.update(curves)
        report.notes.append(
            "perfsaciterations, architectures_iterations: every checkpoint's stored (validation) "
            "evaluation; nothing is selected on them"
        )
    for rows in report.tables.values():
        with_ok_sum(rows)
    report.tables = {label: report.tables[label] for label in PAPER_LABELS if label in report.tables}
    return report
