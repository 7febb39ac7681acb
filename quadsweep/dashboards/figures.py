"""The report's figures (matplotlib, files on disk): query tracking of PID2 and of the best
network (regenerated exactly from the checkpoint and the query seed), OK metrics against
training steps per algorithm, per architecture, and against a condition's severity.

Figures use matplotlib's object-oriented ``Figure`` API, which needs no pyplot and no global
backend switch, so importing this module changes nothing for anyone else."""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from quadsweep.env.conditions import KINDS, Condition
from quadsweep.pipeline.evaluate import regenerate_trace
from quadsweep.pipeline.falsify import CLAUSES, worst_plateau_time
from quadsweep.pipeline.spec import BASELINES, TrialSpec
from quadsweep.pipeline.trial import checkpoint_controller
from quadsweep.store import schema as S

OK_LABELS = {S.OK_RISE: "OK rise", S.OK_OFFSET: "OK offset", S.OK_OVERSHOOT: "OK overshoot"}


def _controller(out: Path, row: dict):
    spec = TrialSpec.from_stored(json.loads(row["spec_json"]))
    return spec, checkpoint_controller(out, spec, row["checkpoint_step"])


def tracking_figure(out: Path, rows: list[tuple[str, dict]], path: Path, seconds: float = 8.0) -> Path:
    """Episode 0 of the evaluation queries, all three axes, for each (label, evaluation row)."""
    fig = Figure(figsize=(10, 7))
    axes = fig.subplots(3, 1, sharex=True)
    query_drawn = False
    for label, row in rows:
        spec, ctl = _controller(out, row)
        cond = row["test_condition"]
        trace = regenerate_trace(
            ctl, spec.eval, Condition(cond, None if cond == "nominal" else row[S.SEVERITY]), spec.model
        )
        keep = trace.t <= seconds
        for a, (ax, name) in enumerate(zip(axes, ("p", "q", "r"), strict=True)):
            if not query_drawn:
                ax.step(
                    trace.t[keep], trace.query[0, keep, a], where="post", color="black", lw=1.2, label="query"
                )
            ax.plot(trace.t[keep], getattr(trace, name)[0, keep], lw=1.0, label=label)
            ax.set_ylabel(f"{name} (rad/s)")
        query_drawn = True
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle("Query tracking, evaluation episode 0")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    return path


def training_figure(rows: list[dict], path: Path, condition: str = "nominal") -> Path:
    """Mean OK columns over each algorithm's trials against training steps."""
    fig = Figure(figsize=(12, 3.6))
    axes = fig.subplots(1, 3, sharey=True)
    nets = [r for r in rows if r["algo"] not in BASELINES and r["test_condition"] == condition]
    for metric, ax in zip(OK_LABELS, axes, strict=True):
        by_algo: dict[str, dict[int, list[float]]] = defaultdict(lambda: defaultdict(list))
        for r in nets:
            by_algo[r["algo"]][r["checkpoint_step"]].append(r[metric])
        for algo, steps in sorted(by_algo.items()):
            xs = sorted(steps)
            ax.plot(xs, [np.nanmean(steps[x]) for x in xs], marker="o", label=algo)
        for pid in ("pid2", "pid1"):
            ref = [r[metric] for r in rows if r["algo"] == pid and r["test_condition"] == condition]
            if ref:
                ax.axhline(ref[0], ls="--", lw=1, color="grey" if pid == "pid1" else "black", label=pid)
        ax.set_title(OK_LABELS[metric])
        ax.set_xlabel("training steps")
    axes[0].set_ylabel("%")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    return path


def architecture_figure(rows: list[dict], path: Path, condition: str = "nominal") -> Path:
    """OK columns of each architecture's last checkpoint (mean over its trials)."""
    nets = [r for r in rows if r["algo"] not in BASELINES and r["test_condition"] == condition]
    last: dict[str, int] = {}
    for r in nets:
        last[r["trial_id"]] = max(last.get(r["trial_id"], 0), r["checkpoint_step"])
    groups: dict[str, list[dict]] = defaultdict(list)
    for r in nets:
        if r["checkpoint_step"] == last[r["trial_id"]]:
            groups[f"{r['algo']} {r['layers']}"].append(r)
    names = sorted(groups)
    fig = Figure(figsize=(max(6, 0.6 * len(names) + 3), 3.8))
    ax = fig.subplots()
    width = 0.8 / len(OK_LABELS)
    for k, metric in enumerate(OK_LABELS):
        ax.bar(
            np.arange(len(names)) + k * width,
            [np.nanmean([r[metric] for r in groups[n]]) for n in names],
            width,
            label=OK_LABELS[metric],
        )
    ax.set_xticks(np.arange(len(names)) + width, names, rotation=45, ha="right", fontsize=8)
    ax.set_ylabel("% (last checkpoint)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    return path


def severity_figure(curves: list[dict], path: Path) -> Path:
    """The three OK columns against severity: one row of panels per condition, one line per
    controller (rows of the report's ``severity_curves`` table)."""
    conditions = sorted({r["condition"] for r in curves})
    fig = Figure(figsize=(12, 3.4 * len(conditions)))
    axes = np.atleast_2d(fig.subplots(len(conditions), 3, sharey=True, squeeze=False))
    for row_axes, condition in zip(axes, conditions, strict=True):
        by_controller: dict[str, list[dict]] = defaultdict(list)
        for r in curves:
            if r["condition"] == condition:
                by_controller[r["controller"]].append(r)
        for metric, ax in zip(OK_LABELS, row_axes, strict=True):
            for name, rows in sorted(by_controller.items()):
                rows = sorted(rows, key=lambda r: r[S.SEVERITY])
                ax.plot([r[S.SEVERITY] for r in rows], [r[metric] for r in rows], marker="o", label=name)
            ax.set_title(f"{OK_LABELS[metric]}, {condition}")
            ax.set_xlabel(f"severity ({KINDS[condition].severity_unit})")
        row_axes[0].set_ylabel("%")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    return path


def worst_case_figure(trace, axis: int, clause: str, value: float, title: str, path: Path) -> Path:
    """A falsification's worst episode: the three axes' rates against the query, the axis
    whose ``clause`` margin is lowest (``value``, rad/s) in red, and the wind or the motor
    loss below when the episode had one."""
    windy = bool(np.any(trace.wind[0]))
    fig = Figure(figsize=(10, 8 if windy else 7))
    axes = fig.subplots(4 if windy else 3, 1, sharex=True)
    for a, name in enumerate(("p", "q", "r")):
        ax = axes[a]
        ax.step(trace.t, trace.query[0, :, a], where="post", color="black", lw=1.1, label="query")
        ax.plot(
            trace.t, getattr(trace, name)[0], lw=1.0, color="tab:red" if a == axis else "tab:blue", label=name
        )
        ax.set_ylabel(f"{name} (rad/s)")
    name = "pqr"[axis]
    at = worst_plateau_time(trace, axis, CLAUSES.index(clause))
    if at == at:  # the plateau the worst margin belongs to, on every panel
        for ax in axes:
            ax.axvline(at, color="tab:red", lw=0.8, ls=":")
    axes[axis].set_title(
        f"worst: {clause} on {name}, the plateau from {at:.2f} s, margin {value:.4f} rad/s",
        fontsize=9,
        loc="left",
    )
    if windy:
        axes[3].plot(trace.t, np.linalg.norm(trace.wind[0], axis=-1), color="tab:gray")
        axes[3].set_ylabel("wind (m/s)")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t (s)")
    loss = 1.0 - float(trace.failure_factor[0])
    fig.suptitle(title + (f" (motor 1 loss {loss:.3f})" if loss > 0 else ""))
    fig.tight_layout()
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    fig.savefig(tmp, dpi=90)
    tmp.replace(path)
    return path


WORST_CASE_SOURCES = (
    "pids_and_best_networks",
    "robustness",
    "trained_under_motor_failure",
    "trained_under_wind",
)


def worst_case_figures(
    out: Path, tables: dict[str, list[dict]], by_key: dict, directory: Path
) -> dict[str, Path]:
    """The worst case found for each PID and selected network of the main tables (eval.falsify),
    replayed from the falsification table: a figure each, titled by controller and condition."""
    from quadsweep.pipeline.falsify import judge
    from quadsweep.pipeline.worst_case_file import parse_worst_case
    from quadsweep.store.database import read_rows

    found = {
        (r["trial_id"], r["checkpoint_step"], r["test_condition"], r[S.SEVERITY]): r
        for r in read_rows(
            out,
            f"SELECT * FROM falsification QUALIFY row_number() OVER (PARTITION BY trial_id, checkpoint_step, "
            f"test_condition, severity ORDER BY {S.WORST_ROBUSTNESS}) = 1",
        )
    }
    images: dict[str, Path] = {}
    for name in WORST_CASE_SOURCES:
        for row in tables.get(name, []):
            key = (row.get("trial_id"), row.get("checkpoint_step"), row["condition"], row[S.SEVERITY])
            if key not in found or key not in by_key:
                continue
            title = f"Worst case: {row['controller']} under {row['condition']}"
            if title in images:
                continue
            f = found[key]
            spec, ctl = _controller(out, by_key[key])
            space, cand = parse_worst_case(json.loads(f["worst_case_json"]))
            judged = judge(ctl, space, [cand], spec.eval.stl_preset)
            margins = judged.margins[0]
            axis, clause = np.unravel_index(int(np.argmin(margins)), margins.shape)
            path = directory / f"worst_{len(images)}.png"
            images[title] = worst_case_figure(
                judged.trace,
                int(axis),
                CLAUSES[int(clause)],
                float(margins.min()),
                f"{row['controller']}: worst of {f['tried']} ({f['optimizer']}), {row['condition']}",
                path,
            )
    return images


def profile_figure(rows: list[dict], path: Path, condition: str = "nominal") -> Path:
    """rliable's performance profiles: per algorithm, the share of its (seed, checkpoint)
    evaluations under ``condition`` whose STL score is above each level; PID2 as a line."""
    from quadsweep.dashboards.statistics import performance_profiles

    scores: dict[str, list[float]] = defaultdict(list)
    pid2 = None
    for r in rows:
        if r["test_condition"] != condition or r[S.STL_SCORE] is None or r[S.STL_SCORE] != r[S.STL_SCORE]:
            continue
        if r["algo"] == "pid2":
            pid2 = r[S.STL_SCORE]
        elif r["algo"] not in BASELINES:
            scores[r["algo"]].append(r[S.STL_SCORE])
    taus = np.linspace(0.0, 100.0, 201)
    fig = Figure(figsize=(7, 4.5))
    ax = fig.subplots()
    for algo, profile in sorted(performance_profiles(dict(scores), taus).items()):
        ax.plot(taus, profile, label=f"{algo} ({len(scores[algo])} checkpoints)")
    if pid2 is not None:
        ax.axvline(pid2, color="black", ls="--", lw=1, label=f"PID2 ({pid2:.1f})")
    ax.set_xlabel(f"STL score (mean of the three OK columns), {condition}")
    ax.set_ylabel("share of checkpoints above")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    return path


def iterations_figure(rows: list[dict], path: Path, title: str) -> Path:
    """The three OK columns of one trial against training steps (``--paper``'s perfsaciterations)."""
    fig = Figure(figsize=(7, 3.6))
    ax = fig.subplots()
    steps = [r["step"] for r in rows]
    for metric, label in OK_LABELS.items():
        ax.plot(steps, [r[metric] for r in rows], marker="o", label=label)
    ax.set_xlabel("training steps")
    ax.set_ylabel("%")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    return path


def architectures_iterations_figure(rows: list[dict], path: Path, metric: str = S.OK_RISE) -> Path:
    """One line per architecture: ``metric`` against training steps, a panel per depth."""
    by_arch: dict[tuple[int, str], list[dict]] = defaultdict(list)
    for r in rows:
        by_arch[(r["architecture"].count("x") + 1, r["architecture"])].append(r)
    depths = sorted({d for d, _ in by_arch})
    fig = Figure(figsize=(3.2 * len(depths) + 1, 3.4))
    axes = np.atleast_1d(fig.subplots(1, len(depths), sharey=True))
    for ax, depth in zip(axes, depths, strict=True):
        for (d, arch), members in sorted(by_arch.items(), key=lambda kv: (kv[0][0], len(kv[0][1]), kv[0][1])):
            if d == depth:
                members = sorted(members, key=lambda r: r["step"])
                ax.plot([r["step"] for r in members], [r[metric] for r in members], marker=".", label=arch)
        ax.set_title(f"{depth} layer{'s' if depth > 1 else ''}", fontsize=9)
        ax.set_xlabel("training steps")
        ax.legend(fontsize=6)
    axes[0].set_ylabel(f"{OK_LABELS.get(metric, metric)} (%)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    return path


def architecture_heatmap(rows: list[dict], path: Path, value: str = "ok_sum") -> Path:
    """The whole grid at a glance: for each algorithm (rows of panels) and observation set
    (columns), ``value`` of every depth x width cell, annotated."""
    algos = sorted({r["algo"] for r in rows})
    sets = sorted({r["obs"] for r in rows})
    depths = sorted({r["depth"] for r in rows})
    widths = sorted({r["width"] for r in rows})
    fig = Figure(figsize=(2.4 * len(sets) + 1.5, 2.0 * len(algos) + 0.8))
    axes = np.atleast_2d(fig.subplots(len(algos), len(sets), squeeze=False))
    image = None
    for i, algo in enumerate(algos):
        for j, obs in enumerate(sets):
            grid = np.full((len(depths), len(widths)), np.nan)
            for r in rows:
                if r["algo"] == algo and r["obs"] == obs and r.get(value) is not None:
                    grid[depths.index(r["depth"]), widths.index(r["width"])] = r[value]
            ax = axes[i, j]
            image = ax.imshow(grid, vmin=0, vmax=300, cmap="viridis", aspect="auto", origin="lower")
            for (y, x), v in np.ndenumerate(grid):
                if np.isfinite(v):
                    colour = "white" if v < 200 else "black"
                    ax.text(x, y, f"{v:.0f}", ha="center", va="center", fontsize=6, color=colour)
            ax.set_xticks(range(len(widths)), [str(w) for w in widths], fontsize=7)
            ax.set_yticks(range(len(depths)), [str(d) for d in depths], fontsize=7)
            if i == 0:
                ax.set_title(obs, fontsize=8)
            if j == 0:
                ax.set_ylabel(f"{algo}\ndepth", fontsize=8)
            if i == len(algos) - 1:
                ax.set_xlabel("width", fontsize=8)
    if image is not None:
        fig.colorbar(image, ax=axes, shrink=0.8, label="OK sum (rise + offset + overshoot)")
    fig.savefig(path, dpi=90)
    return path
