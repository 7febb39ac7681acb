"""``sweep run GRID.yaml``: run a grid on Ray Tune into an experiment database."""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

import typer

from quadsweep.cli.errors import reports_bad_input
from quadsweep.errors import InputError


@reports_bad_input
def run(
    grid_file: Path = typer.Argument(..., help="grid.yaml"),
    workers: int | None = typer.Option(None, help="concurrent trials (default: the grid's, else CPUs)"),
    address: str | None = typer.Option(None, help="an existing Ray cluster: auto or HOST:PORT"),
    out: Path | None = typer.Option(None, help="output directory (default: runs/<grid name>)"),
    max_failures: int = typer.Option(2, help="retries of a failing trial"),
    dry_run: bool = typer.Option(
        False, "--dry-run", help="print the trials, steps, CPU-hours and wall time; start nothing"
    ),
    only: list[str] = typer.Option(
        [], "--only", metavar="KEY=VALUE[,VALUE]", help="run only the points with these values (repeatable)"
    ),
    remeasure: bool = typer.Option(
        False, "--remeasure", help="with --dry-run: time the rates again, not this machine's kept ones"
    ),
) -> None:
    """Train and evaluate every point of a grid; resume where a previous run stopped."""
    from quadsweep.sweep.grid import load_grid
    from quadsweep.sweep.grid_part import select_points

    grid = load_grid(grid_file)
    part = select_points(grid, only)
    out = out or Path("runs") / grid.name
    if workers is not None and workers <= 0:
        raise InputError(f"--workers: expected a positive number, got {workers}")
    if remeasure and not dry_run:
        raise InputError("--remeasure: expected together with --dry-run (it re-times the dry run's rates)")
    if dry_run:
        from quadsweep.sweep.estimate import estimate, estimate_lines

        typer.echo("\n".join(estimate_lines(grid, estimate(part, out, workers, remeasure))))
        return
    from quadsweep.sweep.live import LiveView
    from quadsweep.sweep.orchestrate import run_sweep

    # a person watching: a live table; otherwise plain lines
    with LiveView() if sys.stdout.isatty() else contextlib.nullcontext() as live:
        summary = run_sweep(part, out, workers, address, max_failures, echo=typer.echo, live=live)
    stopped = f", {summary.stopped} stopped early" if summary.stopped else ""
    typer.echo(
        f"{summary.completed}/{summary.total} trials completed{stopped}, {summary.failed} failed "
        f"({summary.skipped} were already done)"
    )
    typer.echo(f"database: {summary.database}")
    typer.echo(f"next: sweep report {out}   |   sweep dashboard {out}")
    if not summary.ok:
        typer.echo("not every trial completed: run the same command again to resume", err=True)
        raise typer.Exit(1)
