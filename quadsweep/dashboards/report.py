"""``sweep report``: the paper's tables (md, csv, json, html) with figures, or the sweep as
one standalone HiPlot page."""

from __future__ import annotations

import base64
import csv
import html
import io
import json
import math
from pathlib import Path

from quadsweep.dashboards.published import PUBLISHED_PID_ROWS
from quadsweep.dashboards.statistics import Bootstrap
from quadsweep.dashboards.tables import RULE, Report, build_report, load_rows
from quadsweep.errors import InputError
from quadsweep.pipeline.spec import BASELINES
from quadsweep.store import schema as S
from quadsweep.store.atomic import write_text

FORMATS = ("md", "csv", "json", "html", "hiplot")
TITLES = {
    "pids_and_best_networks": "PIDs and best networks, nominal",
    "observation_sets": "Influence of the observation set (nominal)",
    "robustness": "Nominal-trained best networks and PIDs under perturbations",
    "trained_under_motor_failure": "Networks trained under motor failure",
    "trained_under_wind": "Networks trained under wind",
    "trained_under_mixture": "Networks trained under a mixture of conditions, under each",
    "severity_curves": "PIDs and nominal best networks against the condition's severity",
    "selected_per_seed": "Each seed's selected checkpoint, per recipe, under its training condition",
    "per_axis": "Per axis (roll, pitch, yaw), and the share of time at the physics' limits",
    "seed_spread": "Spread over seeds of the selected checkpoint (median, min, max; IQM and its CI)",
    "probability_of_improvement": "Probability of improvement: that one recipe's seed beats another's",
}


def add_published(report: Report) -> None:
    """The paper's published PID rows beside ours, under the same tables."""
    for rows in report.tables.values():
        extra = []
        for row in rows:
            key = (row["controller"], row["condition"])
            if key in PUBLISHED_PID_ROWS:
                pub = dict(zip(S.METRICS, PUBLISHED_PID_ROWS[key], strict=True))
                extra.append(
                    (
                        row,
                        {
                            "controller": f"{row['controller']} (published)",
                            "condition": row["condition"],
                            S.SEVERITY: row.get(S.SEVERITY),
                            **pub,
                        },
                    )
                )
        for row, pub in reversed(extra):
            rows.insert(rows.index(row) + 1, pub)
    report.notes.append(
        "(published) rows: the paper's numbers, from the `original` model; compare "
        "with a sweep run with `model: original`"
    )


def _condition(row: dict) -> str:
    """``wind (3)``: the condition and its severity; nominal alone."""
    sev, name = row.get(S.SEVERITY), row["condition"]
    return name if name == "nominal" or sev is None else f"{name} ({sev:g})"


def _cell(value, metric: str = "") -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    # chatter is about 0.08: two decimals would hide the differences that matter
    if metric == S.WORST_ROBUSTNESS:  # rad/s: a violation of a 0.2 rad/s step's 10% is 0.02
        return f"{value:.4f}"
    return f"{value:.3f}" if metric == S.CHATTER else f"{value:.2f}"


def columns_of(table: str, falsified: bool = False) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(metric names, headers) of a report table: the paper's columns (then, for a sweep with
    falsifications, the worst case found), or the per-axis ones; ``--paper``'s tables add
    the OK sum."""
    from quadsweep.dashboards.paper import OK_SUM, PAPER_LABELS

    if table in PAPER_LABELS:
        return (*S.TABLE_METRICS, OK_SUM), (*S.TABLE_HEADERS, "OK sum")
    if table == "per_axis":
        return S.PER_AXIS_METRICS, S.PER_AXIS_HEADERS
    if table == "probability_of_improvement":
        return (S.OK_RISE, S.OK_OFFSET, S.OK_OVERSHOOT, S.STL_SCORE), (
            "OK rise",
            "OK off",
            "OK ovs",
            "STL score",
        )
    if falsified:
        return (*S.TABLE_METRICS, S.WORST_ROBUSTNESS), (*S.TABLE_HEADERS, "worst rob. (rad/s)")
    return S.TABLE_METRICS, S.TABLE_HEADERS


def falsified(report: Report) -> bool:
    """Whether any row of the report has a falsification's worst case."""
    return any(r.get(S.WORST_ROBUSTNESS) is not None for rows in report.tables.values() for r in rows)


def title_of(report: Report, name: str) -> str:
    return report.titles.get(name) or TITLES.get(name, name)


def render_md(report: Report, images: dict[str, str]) -> str:
    lines = []
    for name, rows in report.tables.items():
        metrics, headers = columns_of(name, falsified(report))
        lines += [
            f"## {title_of(report, name)}" + (f" (`{name}`)" if name in report.titles else ""),
            "",
            "| controller | condition | " + " | ".join(headers) + " |",
            "|---|---|" + "---|" * len(headers),
        ]
        for r in rows:
            lines.append(
                f"| {r['controller']} | {_condition(r)} | "
                + " | ".join(_cell(r.get(m), m) for m in metrics)
                + " |"
            )
        lines.append("")
    for title, src in images.items():
        lines += [f"![{title}]({src})", ""]
    lines += [f"- {n}" for n in report.notes]
    return "\n".join(lines) + "\n"


def render_csv(report: Report) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf)
    extra = (*S.PER_AXIS_METRICS, S.WORST_ROBUSTNESS)
    if report.titles:  # --paper: whose figures a row holds, and their sum
        extra = ("source", "ok_sum", *extra)
    writer.writerow(["table", "controller", "condition", S.SEVERITY, *S.TABLE_METRICS, *extra])
    for name, rows in report.tables.items():
        for r in rows:
            writer.writerow(
                [
                    name,
                    r["controller"],
                    r["condition"],
                    r.get(S.SEVERITY),
                    *(r.get(m) for m in (*S.TABLE_METRICS, *extra)),
                ]
            )
    return buf.getvalue()


def render_json(report: Report) -> str:
    def clean(v):
        return None if isinstance(v, float) and math.isnan(v) else v

    tables = {
        name: [{k: clean(v) for k, v in r.items()} for r in rows] for name, rows in report.tables.items()
    }
    if not report.titles:
        return json.dumps({"tables": tables})
    captions = {name: report.titles[name] for name in tables}
    return json.dumps({"tables": tables, "captions": captions, "notes": report.notes})


def render_html(report: Report, images: dict[str, Path]) -> str:
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'><title>quadsweep report</title>",
        "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse;margin:1em 0}"
        "td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}td:first-child,td:nth-child(2)"
        "{text-align:left}</style></head><body><h1>quadsweep report</h1>",
    ]
    for name, rows in report.tables.items():
        metrics, headers = columns_of(name, falsified(report))
        parts.append(
            f"<h2>{html.escape(title_of(report, name))}</h2><table><tr><th>controller</th>"
            "<th>condition</th>" + "".join(f"<th>{h}</th>" for h in headers) + "</tr>"
        )
        for r in rows:
            parts.append(
                f"<tr><td>{html.escape(r['controller'])}</td><td>{html.escape(_condition(r))}</td>"
                + "".join(f"<td>{_cell(r.get(m), m)}</td>" for m in metrics)
                + "</tr>"
            )
        parts.append("</table>")
    for title, path in images.items():
        data = base64.b64encode(path.read_bytes()).decode()
        parts.append(
            f"<h2>{html.escape(title)}</h2><img alt='{html.escape(title)}' "
            f"src='data:image/png;base64,{data}'>"
        )
    parts.append("<ul>" + "".join(f"<li>{html.escape(n)}</li>" for n in report.notes) + "</ul></body></html>")
    return "".join(parts)


def paper_figures(report: Report, directory: Path) -> dict[str, Path]:
    """``--paper``'s figures: the SAC 32x32 convergence, OK rise per architecture, the grid."""
    from quadsweep.dashboards import figures

    directory.mkdir(parents=True, exist_ok=True)
    images: dict[str, Path] = {}
    if rows := report.tables.get("perfsaciterations"):
        title = report.titles["perfsaciterations"]
        images[title] = figures.iterations_figure(rows, directory / "perfsaciterations.png", title)
    if rows := report.tables.get("architectures_iterations"):
        images[report.titles["architectures_iterations"]] = figures.architectures_iterations_figure(
            rows, directory / "architectures_iterations.png"
        )
    if rows := report.tables.get("architectures"):
        images[report.titles["architectures"]] = figures.architecture_heatmap(
            rows, directory / "architectures.png"
        )
    return images


def make_figures(out: Path, report: Report, directory: Path) -> dict[str, Path]:
    """The report's figures, written under ``directory``."""
    from quadsweep.dashboards import figures

    if report.titles:
        return paper_figures(report, directory)
    directory.mkdir(parents=True, exist_ok=True)
    rows = load_rows(out)
    by_key = {(r["trial_id"], r["checkpoint_step"], r["test_condition"], r[S.SEVERITY]): r for r in rows}
    images: dict[str, Path] = {}
    table = [
        r for r in report.tables.get("pids_and_best_networks", []) if "(published)" not in r["controller"]
    ]
    pid2 = [r for r in table if r["controller"] == "pid2"]
    nets = [r for r in table if r["controller"] not in BASELINES]
    best = sorted(nets, key=RULE.score, reverse=True)[:1]
    tracked = [
        (r["controller"], by_key[(r["trial_id"], r["checkpoint_step"], r["condition"], r[S.SEVERITY])])
        for r in pid2 + best
    ]
    if tracked:
        images["Query tracking: PID2 and the best networks"] = figures.tracking_figure(
            out, tracked[:3], directory / "tracking.png"
        )
    if any(r["algo"] not in BASELINES for r in rows):
        images["OK metrics against training steps"] = figures.training_figure(
            rows, directory / "training.png"
        )
        images["OK metrics per architecture"] = figures.architecture_figure(
            rows, directory / "architectures.png"
        )
    if falsified(report):
        images.update(figures.worst_case_figures(out, report.tables, by_key, directory))
    if any(r["algo"] not in BASELINES for r in rows):
        images["Performance profiles: share of checkpoints above each STL score"] = figures.profile_figure(
            rows, directory / "profiles.png"
        )
    if curves := report.tables.get("severity_curves"):
        images["Robustness curves: OK metrics against severity"] = figures.severity_figure(
            curves, directory / "severity.png"
        )
    return images


def write_report(
    out: str | Path,
    fmt: str,
    dest: Path | None,
    compare_published: bool = False,
    test_seed: int | None = None,
    boot: Bootstrap | None = None,
    paper: bool = False,
) -> str:
    """Render a report (``paper``: the paper's own tables, :mod:`quadsweep.dashboards.paper`);
    returns the text (also written to ``dest`` when given)."""
    out = Path(out)
    if fmt not in FORMATS:
        raise InputError(f"--format: unknown value {fmt!r}; expected one of {', '.join(FORMATS)}")
    if fmt == "hiplot":
        from quadsweep.dashboards.hiplot_app import build_experiment

        if dest is None:
            raise InputError("--format hiplot needs --out FILE.html")
        load_rows(out)  # the same checks as the other formats
        build_experiment(out).to_html(str(dest))
        return f"wrote {dest}"
    if paper:
        from quadsweep.dashboards.paper import build_paper

        report = build_paper(out, 1000 if test_seed is None else test_seed)
    else:
        report = build_report(out, test_seed, boot or Bootstrap())
    if compare_published and not paper:  # --paper has the published rows beside its own
        add_published(report)
    images: dict[str, Path] = {}
    if fmt in ("md", "html"):
        fig_dir = (dest.parent / f"{dest.stem}_figures") if dest else out / "report_figures"
        images = make_figures(out, report, fig_dir)
    if fmt == "md":
        base = dest.parent if dest else None
        text = render_md(report, {t: str(p.relative_to(base) if base else p) for t, p in images.items()})
    elif fmt == "csv":
        text = render_csv(report)
    elif fmt == "json":
        text = render_json(report)
    else:
        text = render_html(report, images)
    if dest is not None:
        write_text(dest, text)
    return text
