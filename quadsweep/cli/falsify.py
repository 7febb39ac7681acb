"""``sweep falsify``: search one controller's worst query (and disturbance) against the spec."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from quadsweep.cli.errors import reports_bad_input


@reports_bad_input
def falsify(
    controller: str = typer.Option(..., help="pid1, pid2 or the path of an SB3 checkpoint zip"),
    condition: str = typer.Option("nominal", help="nominal, motor_failure or wind (also searches it)"),
    severity: float | None = typer.Option(
        None, help="the condition's severity: the largest gust peak, or the largest motor loss searched"
    ),
    query_class: str = typer.Option("easy", help="easy, medium or hard: the search's bounds"),
    amplitude: str | None = typer.Option(None, help="LO,HI: narrower amplitudes (rad/s), within the class"),
    duration: str | None = typer.Option(None, help="LO,HI: narrower plateau durations (s), within the class"),
    min_step: float | None = typer.Option(
        None, help="smallest change between plateaus, rad/s (default: the spec's d, 0.05; 0: the class's)"
    ),
    budget: int = typer.Option(2000, help="candidates to judge"),
    optimizer: str = typer.Option("cma", help="cma (CMA-ES) or random (uniform random search)"),
    objective: str = typer.Option(
        "all", help="all (the whole spec) or one clause: overshoot, offset, rising"
    ),
    seed: int = typer.Option(0, help="search seed"),
    model: str = typer.Option("paper", help="model preset: paper or original (a checkpoint: its trial's)"),
    stl_preset: str = typer.Option("published", help="published or paper-text"),
    obs: str | None = typer.Option(None, help="observation set of a checkpoint (default: its trial's)"),
    train_condition: str | None = typer.Option(None, help="condition the checkpoint was trained under"),
    box: Path | None = typer.Option(
        None, help="BOX.json: search only inside this box (its states, step and condition; sweep verify's)"
    ),
    out: Path = typer.Option(Path("runs/falsify"), help="writes worst_case.json and worst_case.png here"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object"),
) -> None:
    """Search BUDGET candidate episodes for the lowest robustness of the spec; write the
    worst case (replay it with sweep evaluate --query-file) and its trace figure."""
    from quadsweep.dashboards.figures import worst_case_figure
    from quadsweep.pipeline.worst_case import parse_range, search_worst_case
    from quadsweep.stl.observers import CLAUSES

    found = search_worst_case(
        controller, condition=condition, severity=severity, query_class=query_class,
        amplitude=parse_range(amplitude, "amplitude"), duration=parse_range(duration, "duration"),
        min_step=min_step, budget=budget, optimizer=optimizer, objective=objective, seed=seed, model=model,
        stl_preset=stl_preset, obs=obs, train_condition=train_condition, box=box,
    )  # fmt: skip
    found.write(out)
    res = found.result
    title = f"{controller}: worst of {res.tried} ({optimizer}), {found.condition}"
    worst = float(res.worst_margins.min())
    clause = CLAUSES[res.worst_clause]
    worst_case_figure(res.trace, res.worst_axis, clause, worst, title, out / "worst_case.png")
    typer.echo(json.dumps(found.summary(out)) if as_json else "\n".join(found.lines(out)))
