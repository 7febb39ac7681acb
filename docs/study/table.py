"""The study's tables: each finished bracket's trials and bill, and the store at its scale."""

from __future__ import annotations

import functools
import json
import statistics

from bench.tables import ROOT, md_table, ok3

STUDY = ROOT / "docs" / "study"


def finished_brackets() -> list[dict]:
    """Every finished bracket of the study (``docs/study/*.bracket.json``, ``bench/bracket.py``)."""
    return [json.loads(p.read_text()) for p in sorted((ROOT / "docs" / "study").glob("*.bracket.json"))]


def brackets_source(kept: list[dict]) -> str:
    beside = "; ".join(f"{b['bracket']}: {b['beside']}" for b in kept)
    return (
        f"Source: `docs/study/*.bracket.json`; `python -m bench.bracket OUT --time TIME`. Beside: {beside}."
    )


@functools.cache
def model_share(n_trials: int) -> float:
    """``sweep.estimate``'s model of ASHA's share for a bracket of ``n_trials`` learned trials
    under the study's scheduler (``grids/paper-fast.yaml``)."""
    from quadsweep.sweep.estimate import asha_expected_share
    from quadsweep.sweep.grid import load_grid

    grid = load_grid(ROOT / "grids" / "paper-fast.yaml")
    checkpoints = grid.trials[0].checkpoints
    return asha_expected_share(n_trials, grid.tune.grace_period, grid.tune.reduction_factor, checkpoints)


def study_brackets_table() -> str:
    """``docs/paper.md``: each finished bracket's trials and bill, ASHA's share beside the
    estimator's model, and its record's size; then the whole."""
    kept, rows = finished_brackets(), []
    for b in kept:
        r = b["result"]
        states = ", ".join(f"{n} {state}" for state, n in sorted(r["by_status"].items()))
        record = ROOT / "docs" / "study" / f"{b['bracket']}.record.zip"
        learned = b["bracket"] != "pid"
        rows.append(
            [
                f"`{b['bracket']}`",
                f"{r['trials']} ({states})",
                f"{r['train_cpu_s']:,.0f}",
                f"{r['eval_s']:,.0f}",
                f"{r['driver_cpu_s']:,.0f}",
                f"{r['wall_s']:,.0f}",
                f"{r['asha_share_measured']:.3f} ({model_share(r['trials']):.3f})" if learned else "-",
                f"{record.stat().st_size / 1e6:.2f}" if record.exists() else "-",
            ]
        )
    total = {
        k: sum(b["result"][k] for b in kept)
        for k in ("trials", "train_cpu_s", "eval_s", "driver_cpu_s", "wall_s")
    }
    cpu_h = (total["train_cpu_s"] + total["eval_s"] + total["driver_cpu_s"]) / 3600
    records = sum(p.stat().st_size for p in STUDY.glob("*.record.zip")) / 1e6
    rows.append(
        [
            "**the whole**",
            f"{total['trials']}",
            f"{total['train_cpu_s']:,.0f}",
            f"{total['eval_s']:,.0f}",
            f"{total['driver_cpu_s']:,.0f}",
            f"{total['wall_s']:,.0f}",
            f"{cpu_h:.2f} CPU-h",
            f"{records:.2f}",
        ]
    )
    header = [
        "bracket",
        "trials",
        "train CPU-s",
        "eval s",
        "driver CPU-s",
        "wall s",
        "ASHA share (model)",
        "record MB",
    ]
    return md_table(header, rows, brackets_source(kept))


def study_scale_table() -> str:
    """``docs/benchmarks.md``: the store at the study's real scale, per finished bracket."""
    kept, rows = finished_brackets(), []
    for b in kept:
        r = b["result"]
        rows.append(
            [
                f"`{b['bracket']}`",
                r["trials"],
                f"{r['duckdb_mb']:.1f} / {r['parquet_mb']:.1f}",
                f"{1000 * r['ingest_s_first20_median']:.0f} / {1000 * r['ingest_s_last20_median']:.0f}",
                f"{r['driver_rss_mb_max']:,.0f}",
                f"{r['disk_per_trial_mb_median']:.2f} / {r['disk_per_trial_mb_max']:.1f}",
            ]
        )
    header = [
        "bracket",
        "trials",
        "DuckDB / Parquet MB",
        "ingest ms, first 20 / last 20 (median)",
        "driver peak MB",
        "disk per trial MB, median / max",
    ]
    return md_table(header, rows, brackets_source(kept))


REPORT_COMMAND = "sweep report docs/study --paper --format json --out docs/study/tables.json"
# The tables whose rows are compared with the paper's in docs/paper.md; the other three are
# figures (tables.md holds their rows).
COMPARED = [
    "pidnnnominal",
    "influencedim",
    "robustnonnominal",
    "failnonnomnonnom",
    "failnonnomnom",
    "windnonnomnonnom",
    "windnonnomnom",
]
PIDS = ("pid1", "pid2")


def report() -> dict:
    """The study's report (``REPORT_COMMAND``): the paper's tables from the records alone."""
    return json.loads((STUDY / "tables.json").read_text())


def _tested(row: dict) -> str:
    severity = row.get("severity")
    return row["condition"].replace("_", " ") + (f" ({severity:g})" if severity else "")


def paired(rows: list[dict]) -> list[tuple[dict, dict | None]]:
    """Each of our rows with the published row the report put after it (None if it has none)."""
    pairs: list[tuple[dict, dict | None]] = []
    for row in rows:
        if row["source"] == "published" and pairs and pairs[-1][1] is None:
            pairs[-1] = (pairs[-1][0], row)
        elif row["source"] != "published":
            pairs.append((row, None))
    return pairs


def study_tables_table() -> str:
    """``docs/paper.md``: the rows of the paper's seven compared tables, ours beside the paper's."""
    kept, rows = report(), []
    for name in COMPARED:
        for ours, published in paired(kept["tables"][name]):
            rows.append(
                [
                    f"`{name}`",
                    ours["controller"],
                    _tested(ours),
                    ok3(ours),
                    ok3(published) if published else "-",
                    f"{ours['ok_sum']:.1f}" + (f" / {published['ok_sum']:.1f}" if published else ""),
                ]
            )
    header = [
        "table",
        "controller",
        "tested",
        "OK rise / offset / overshoot",
        "published",
        "OK sum / published",
    ]
    source = (
        f"Source: `docs/study/tables.json`; `{REPORT_COMMAND}` (the whole rows and the three figures' "
        "tables: [tables.md](study/tables.md)). Selected on the validation queries (eval seed 0), "
        "reported on fresh test queries (seed 1000); one seed per configuration, as in the paper. "
        "The published rows are the `original` model's, selected on their own test queries."
    )
    return md_table(header, rows, source)


# The findings' rules, fixed before the study's last bracket (ppo-nominal) ran.
BETTER_BY = 5.0  # points of OK sum: a difference below it is within one seed's spread
STABLE_WITHIN = 0.10  # "almost stable": every later checkpoint within 10% of the last third's median


def _algo(row: dict) -> str:
    return row["controller"].split()[0]


def _iqm(values: list[float]) -> str:
    from quadsweep.dashboards.statistics import iqm_ci

    iqm, low, high = iqm_ci(values)
    return f"{iqm:.1f} [{low:.1f}, {high:.1f}]"


def _grid(kept: dict) -> list[dict]:
    return [r for r in kept["tables"]["architectures"] if r["source"] == "ours"]


def _passes_pid2(row: dict, pid2: dict) -> bool:
    """The report's admission rule for a best network, on the OK columns: PID2's OK rise and
    offset or better, OK overshoot at most 5 points below."""
    return (
        row["ok_rise"] >= pid2["ok_rise"]
        and row["ok_offset"] >= pid2["ok_offset"]
        and row["ok_overshoot"] >= pid2["ok_overshoot"] - 5
    )


def finding_best_algorithms(kept: dict) -> list[str]:
    grid = _grid(kept)
    algos = sorted({r["algo"] for r in grid})
    best = {a: max(r["ok_sum"] for r in grid if r["algo"] == a) for a in algos}
    order = sorted(algos, key=lambda a: -best[a])
    measured = "; ".join(
        f"{a.upper()} best {best[a]:.1f}, IQM over its {sum(r['algo'] == a for r in grid)} configurations "
        f"{_iqm([r['ok_sum'] for r in grid if r['algo'] == a])}"
        for a in order
    )
    tied = [a for a in order if best[order[0]] - best[a] < BETTER_BY]
    named = " and ".join(a.upper() for a in tied)
    if set(tied) == {"sac", "ddpg"}:
        verdict = "agrees"
    elif {"sac", "ddpg"} <= set(tied):
        verdict = (
            f"partly: SAC and DDPG are among the best, within {BETTER_BY:g} points of each other ({named})"
        )
    else:
        verdict = f"differs: the best are {named}"
    if "td3" in tied:
        verdict += "; TD3 trains on this study's recipe, 16 updates every 32 steps ([recipes](recipes.md))"
    return ["SAC and DDPG are the best algorithms", measured, verdict]


def finding_early_stability(kept: dict) -> list[str]:
    rows = sorted(kept["tables"]["perfsaciterations"], key=lambda r: r["step"])
    steps, sums = [r["step"] for r in rows], [r["ok_sum"] for r in rows]
    budget = steps[-1]
    late = statistics.median(s for st, s in zip(steps, sums, strict=True) if st > 2 * budget / 3)
    stable = next(
        st for i, st in enumerate(steps) if all(abs(s - late) <= STABLE_WITHIN * late for s in sums[i:])
    )
    measured = (
        f"OK sum {sums[0]:.1f} at {steps[0]:,} steps; within {STABLE_WITHIN:.0%} of the last third's "
        f"median ({late:.1f}) from {stable:,} of {budget:,} steps on (validation queries)"
    )
    verdict = (
        "agrees" if stable <= budget / 3 else f"differs: stable from {stable / budget:.0%} of the budget on"
    )
    return [
        "The metrics almost stabilise in the first third of training (SAC 32x32, err3)",
        measured,
        verdict,
    ]


def finding_observation_sets(kept: dict) -> list[str]:
    grid = _grid(kept)
    sets = ["err3", "rates_err6", "rates_err_thrust7"]
    per_algo = {}
    for a in sorted({r["algo"] for r in grid}):
        best = {o: max(r["ok_sum"] for r in grid if r["algo"] == a and r["obs"] == o) for o in sets}
        per_algo[a] = best
    holds = [a for a, b in per_algo.items() if max(b, key=b.get) == "err3" and min(b, key=b.get) == sets[2]]
    measured = "best OK sum err3 / 6 / 7: " + "; ".join(
        f"{a.upper()} " + " / ".join(f"{b[o]:.1f}" for o in sets) for a, b in per_algo.items()
    )
    measured += "; IQM over all configurations " + " / ".join(
        _iqm([r["ok_sum"] for r in grid if r["obs"] == o]) for o in sets
    )
    verdict = "agrees" if len(holds) == len(per_algo) else f"agrees for {', '.join(holds).upper() or 'none'}"
    return ["The 3-dimensional observation set is best, the 7-dimensional one worst", measured, verdict]


def finding_single_layer(kept: dict) -> list[str]:
    grid = _grid(kept)
    pid2 = next(r for r in kept["tables"]["pidnnnominal"] if r["controller"] == "pid2")
    by_depth = {}
    for d in sorted({r["depth"] for r in grid}):
        at = [r for r in grid if r["depth"] == d]
        by_depth[d] = (sum(_passes_pid2(r, pid2) for r in at), len(at))
    measured = "configurations at PID2's OK columns or better, by depth: " + ", ".join(
        f"{d}: {n}/{m}" for d, (n, m) in by_depth.items()
    )
    n1, m1 = by_depth[1]
    n_deep, m_deep = (sum(c[i] for d, c in by_depth.items() if d > 1) for i in (0, 1))
    deeper = n_deep / m_deep
    verdict = "agrees" if n1 / m1 <= 0.2 and n1 / m1 < deeper else "differs"
    return ["Single-layer networks almost never converge", measured, verdict]


def finding_robust_to_pids(kept: dict) -> list[str]:
    rows = [r for r in kept["tables"]["robustnonnominal"] if r["source"] == "ours"]
    parts, holds = [], True
    for condition in sorted({r["condition"] for r in rows}):
        at = [r for r in rows if r["condition"] == condition]
        nets = [r for r in at if _algo(r) not in PIDS]
        pid = max((r for r in at if _algo(r) in PIDS), key=lambda r: r["ok_sum"])
        worst = min(nets, key=lambda r: r["ok_sum"])
        holds &= worst["ok_sum"] > pid["ok_sum"]
        parts.append(
            f"{_tested(worst)}: the networks {worst['ok_sum']:.1f}-{max(r['ok_sum'] for r in nets):.1f}, "
            f"the better PID ({_algo(pid).upper()}) {pid['ok_sum']:.1f}"
        )
    return [
        "Nominal-trained networks are more robust than the PIDs under failure and wind",
        "OK sum; " + "; ".join(parts),
        "agrees" if holds else "differs",
    ]


def finding_trained_no_better(kept: dict) -> list[str]:
    robust = [r for r in kept["tables"]["robustnonnominal"] if r["source"] == "ours"]
    nominal = [r for r in kept["tables"]["pidnnnominal"] if r["source"] == "ours"]
    cases = [
        ("failnonnomnonnom", "motor_failure", robust),
        ("failnonnomnom", "nominal", nominal),
        ("windnonnomnonnom", "wind", robust),
        ("windnonnomnom", "nominal", nominal),
    ]
    parts, better, worse = [], [], []
    for table, condition, against in cases:
        for row in (r for r in kept["tables"][table] if r["source"] == "ours"):
            algo = _algo(row)
            ref = next((r for r in against if _algo(r) == algo and r["condition"] == condition), None)
            if ref is None:
                continue
            diff = row["ok_sum"] - ref["ok_sum"]
            trained = "failure" if table.startswith("fail") else "wind"
            case = f"{algo.upper()} {trained}-trained, tested {condition.replace('_', ' ')}"
            parts.append(f"{case} {diff:+.1f}")
            if diff >= BETTER_BY:
                better.append(case)
            elif diff <= -BETTER_BY:
                worse.append(case)
    verdict = "agrees" if not better else "differs for " + ", ".join(better)
    if worse:
        verdict += f"; worse for {', '.join(worse)}"
    return [
        "Failure- or wind-trained networks are no better than nominal-trained ones",
        "OK sum against the nominal-trained best of the same algorithm: " + "; ".join(parts),
        verdict,
    ]


FINDINGS = [
    finding_best_algorithms,
    finding_early_stability,
    finding_observation_sets,
    finding_single_layer,
    finding_robust_to_pids,
    finding_trained_no_better,
]


def study_findings_table() -> str:
    """``docs/paper.md``: each claim of the paper, what the study measured, and whether they agree."""
    kept = report()
    rows = [finding(kept) for finding in FINDINGS]
    source = (
        f"Source: `docs/study/tables.json` (`{REPORT_COMMAND}`), by the rules in `docs/study/table.py`: "
        f"a difference of OK sum below {BETTER_BY:g} points is no difference (one seed per configuration); "
        "a network has converged when it meets PID2's OK rise and offset and comes within 5 points of its "
        "OK overshoot (the report's rule for a best network); IQMs are over configurations, with 95% "
        "stratified-bootstrap intervals (rliable). The networks stopped early by ASHA count at their "
        "best checkpoint before the stop."
    )
    return md_table(["the paper's claim", "this study measured", "verdict"], rows, source)


def study_versus_paper_table() -> str:
    """``docs/paper.md``: each algorithm's best network against the paper's row for it, and
    the study's best against both of the paper's best rows (SAC's and DDPG's)."""
    kept = report()
    pairs = [(o, p) for o, p in paired(kept["tables"]["pidnnnominal"]) if _algo(o) not in PIDS]
    columns = ("ok_rise", "ok_offset", "ok_overshoot")
    rows = []
    for ours, published in sorted(pairs, key=lambda pair: -pair[0]["ok_sum"]):
        above = published is not None and all(ours[c] >= published[c] for c in columns)
        rows.append(
            [
                _algo(ours).upper(),
                ours["controller"],
                ok3(ours),
                ok3(published) if published else "-",
                "yes" if above else "no",
            ]
        )
    best = max((o for o, _ in pairs), key=lambda r: r["ok_sum"])
    paper_best = [p for o, p in pairs if p is not None and _algo(o) in ("sac", "ddpg")]
    both = all(best[c] >= p[c] for p in paper_best for c in columns)
    rows.append(
        [
            "**the study's best**",
            best["controller"],
            ok3(best),
            "SAC's and DDPG's rows",
            "yes" if both else "no",
        ]
    )
    header = [
        "algorithm",
        "its best network",
        "OK rise / offset / overshoot",
        "the paper's row",
        "at or above on all three",
    ]
    source = (
        f"Source: `docs/study/tables.json` (`{REPORT_COMMAND}`): the `pidnnnominal` table, "
        "fresh test queries (seed 1000), nominal."
    )
    return md_table(header, rows, source)


TABLES = {
    "study-brackets": study_brackets_table,
    "study-scale": study_scale_table,
    "study-tables": study_tables_table,
    "study-findings": study_findings_table,
    "study-versus-paper": study_versus_paper_table,
}
