"""``sweep verify``: sound lower bounds on a closed loop's clause margins over a box of
episodes, beside the worst case a falsification finds there (:mod:`quadsweep.verify`)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated

import typer

from quadsweep.cli.errors import reports_bad_input
from quadsweep.errors import InputError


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
    from quadsweep.pipeline.box import load_box
    from quadsweep.verify.verify import (
        escapes,
        falsify_box,
        simulate,
        target_of,
        tube_width_ratios,
    )
    from quadsweep.verify.verify import verify as run

    target, preset = target_of(controller, obs, train_condition, model)
    the_box = load_box(box, preset)
    if horizon is not None and horizon < the_box.horizon - 1e-9:
        raise InputError(
            f"--horizon: {horizon:g} s; the plateau's window needs at least {the_box.horizon:g} s"
        )
    if samples < 1:
        raise InputError(f"--samples: {samples}; expected at least 1")
    if horizon is not None:
        the_box = the_box._replace(horizon_s=horizon)
    result = run(target, the_box, split)
    trace = simulate(target, the_box, the_box.sample(samples))
    found = falsify_box(target, the_box, falsify) if falsify else {}
    whole = result.enclosure  # None: the whole box's enclosure was lost (parts may hold)
    ratios = tube_width_ratios(whole, trace) if whole is not None else {}
    escaped = escapes(whole, trace) if whole is not None else 0
    clauses = {
        key: {
            "lower": lower if math.isfinite(lower) else None,  # None: no part's enclosure held
            "verdict": "verified" if lower > 0 else "unknown",
            "verified_share": result.verified_share[key],
            **({"falsify_worst": found[key]} if key in found else {}),
        }
        for key, lower in result.bounds.items()
    }
    summary = {
        "controller": controller,
        "box": the_box.to_dict(),
        "clauses": clauses,
        "seconds": result.seconds,
        "parts": len(result.parts),
        "tube_width_over_spread": ratios,
        "samples": len(trace.state),
        "escaped_samples": escaped,
    }
    if out is not None and whole is None:
        raise InputError(f"--out: the whole box's enclosure was lost, so there is no tube to write to {out}")
    if out is not None:
        from quadsweep.verify.tube import tube_figure, write_tube

        out.mkdir(parents=True, exist_ok=True)
        write_tube(result.enclosure, out / "tube.parquet")
        tube_figure(result.enclosure, trace, the_box, out / "tube.png", f"{controller} on {box.name}")
        summary["out"] = str(out)
    if escaped:  # never, for a sound enclosure: a bug, with its figures
        raise RuntimeError(f"{escaped} simulated samples lie outside the enclosure: {json.dumps(summary)}")
    if as_json:
        typer.echo(json.dumps(summary))
        return
    typer.echo(
        f"{controller} on {box} ({the_box.condition}, model {the_box.model}, {the_box.horizon:g} s): "
        f"{len(result.parts)} part(s) in {result.seconds:.1f} s"
    )
    typer.echo(
        f"  {'clause':<14}{'lower bound':>14}{'verdict':>11}{'share':>8}"
        + ("  falsify worst" if found else "")
    )
    for key, c in clauses.items():
        worst = f"{c['falsify_worst']:15.6f}" if "falsify_worst" in c else ""
        lower = f"{c['lower']:14.6f}" if c["lower"] is not None else f"{'lost':>14}"
        typer.echo(f"  {key:<14}{lower}{c['verdict']:>11}{c['verified_share']:8.1%}{worst}")
    if whole is None:
        typer.echo("  the whole box's enclosure was lost (it grew until a division met 0): a smaller box,")
        typer.echo("  or --split, may hold")
        return
    typer.echo(
        "  tube width at the horizon over the sampled spread: "
        + ", ".join(f"{a} {r:.2f}" for a, r in ratios.items())
        + f" ({len(trace.state)} trajectories, every sample inside)"
    )
