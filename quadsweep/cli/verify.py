"""``sweep verify``: sound lower bounds on a closed loop's clause margins over a box of
episodes, beside the worst case a falsification finds there (:mod:`quadsweep.verify`)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from quadsweep.cli.errors import reports_bad_input


@reports_bad_input
def verify(
    controller: Annotated[str, typer.Option(help="pid1, pid2 or the path of a checkpoint zip")],
    box: Annotated[Path, typer.Option(help="BOX.json: the initial states, the step, the condition")],
    split: Annotated[int, typer.Option(help="parts to split the box into, at most")] = 1,
    horizon: Annotated[
        float | None, typer.Option(help="seconds to enclose (default: the plateau's window)")
    ] = None,
    falsify: Annotated[
        int | None, typer.Option("--falsify", help="also search the box: BUDGET candidates per clause")
    ] = None,
    samples: Annotated[int, typer.Option(help="simulated trajectories held against the tube")] = 10000,
    obs: Annotated[
        str | None, typer.Option(help="observation set of a checkpoint (default: its trial's)")
    ] = None,
    train_condition: Annotated[
        str | None, typer.Option(help="condition the checkpoint was trained under (default: its trial's)")
    ] = None,
    model: Annotated[
        str | None, typer.Option(help="model preset (default: the box's, else the trial's)")
    ] = None,
    out: Annotated[Path | None, typer.Option(help="write the tube and its figure here")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print one JSON object")] = False,
) -> None:
    """Bound every clause of the attitude spec from below over the box: verified where the
    bound is positive, unknown otherwise (a violation is sweep falsify's to show)."""
    from quadsweep.verify.report import verify_controller

    report = verify_controller(
        controller, box, split=split, horizon=horizon, falsify=falsify, samples=samples, obs=obs,
        train_condition=train_condition, model=model,
    )  # fmt: skip
    summary = report.summary()
    if out is not None:
        report.write(out, f"{controller} on {box.name}")
        summary["out"] = str(out)
    typer.echo(json.dumps(summary) if as_json else "\n".join(report.lines(str(box))))
