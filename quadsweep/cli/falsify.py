"""``sweep falsify``: search one controller's worst query (and disturbance) against the spec."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from quadsweep.cli.errors import reports_bad_input
from quadsweep.errors import InputError


def _range(text: str | None, field: str) -> tuple[float, float] | None:
    if text is None:
        return None
    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError:
        raise InputError(f"{field}: expected LO,HI (two numbers), got {text!r}") from None
    return lo, hi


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
    from quadsweep.cli.trial import resolve_controller
    from quadsweep.dashboards.figures import worst_case_figure
    from quadsweep.pipeline.falsify import falsify as search
    from quadsweep.pipeline.falsify import search_space, worst_case_dict, write_worst_case
    from quadsweep.pipeline.trial import spec_of_checkpoint
    from quadsweep.stl.observers import CLAUSES

    trained = None if controller in ("pid1", "pid2") else spec_of_checkpoint(Path(controller))
    model = trained.model if trained else model
    if condition == "nominal" and severity is not None:
        raise InputError(
            "severity: nominal has no disturbance to search; give --condition wind or motor_failure"
        )
    if box is not None:
        from quadsweep.pipeline.box import load_box
        from quadsweep.pipeline.falsify import BoxSearch

        given = [
            name
            for name, value in (
                ("--amplitude", amplitude),
                ("--duration", duration),
                ("--severity", severity),
                ("--min-step", min_step),
            )
            if value is not None
        ]
        if given or condition != "nominal" or query_class != "easy":
            named = ", ".join(given) or "--condition or --query-class"
            raise InputError(f"--box: gives the query and the condition itself; expected no {named}")
        space = BoxSearch(load_box(box, model))
        condition = space.condition
    else:
        space = search_space(
            query_class,
            condition,
            severity,
            model,
            _range(amplitude, "amplitude"),
            _range(duration, "duration"),
            min_step=min_step,
        )
    ctl = resolve_controller(controller, obs, train_condition, model)
    res = search(ctl, space, budget, optimizer, seed, objective, stl_preset)
    clause = CLAUSES[res.worst_clause]
    figures = {
        "robustness": res.worst_value,
        "margins": {
            a: dict(zip(CLAUSES, map(float, res.worst_margins[i]), strict=True)) for i, a in enumerate("pqr")
        },
        "worst_axis": "pqr"[res.worst_axis],
        "worst_clause": clause,
        "tried": res.tried,
        "violating": res.violating,
        "search_s": res.search_s,
    }
    about = {
        **({"box": space.box.to_dict()} if box is not None else {}),
        "controller": controller,
        "optimizer": optimizer,
        "budget": budget,
        "seed": seed,
        "objective": objective,
    }
    out.mkdir(parents=True, exist_ok=True)
    write_worst_case(out / "worst_case.json", worst_case_dict(space, res.worst, **about, **figures))
    title = f"{controller}: worst of {res.tried} ({optimizer}), {condition}"
    worst_case_figure(
        res.trace, res.worst_axis, clause, float(res.worst_margins.min()), title, out / "worst_case.png"
    )
    if as_json:
        typer.echo(
            json.dumps(
                {**about, "condition": condition, "severity": space.severity, **figures, "out": str(out)}
            )
        )
        return
    typer.echo(
        f"{controller} under {condition} (severity {space.severity:g}): {res.tried} candidates ({optimizer}, "
        f"seed {seed}) in {res.search_s:.1f} s; {res.violating} violate the spec"
    )
    typer.echo(f"  worst robustness {res.worst_value:.6f} rad/s: {clause} on {'pqr'[res.worst_axis]}")
    typer.echo("  axis " + "".join(f"{c:>12}" for c in CLAUSES))
    for i, a in enumerate("pqr"):
        typer.echo(f"  {a:<5}" + "".join(f"{m:12.6f}" for m in res.worst_margins[i]))
    typer.echo(f"  {out / 'worst_case.json'} (sweep evaluate --controller {controller} --query-file ...)")
    typer.echo(f"  {out / 'worst_case.png'}")
