"""``sweep report``, ``sweep dashboard`` and ``sweep tensorboard``: the paper's tables and
figures, HiPlot, and the trials' training curves."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Literal

import typer

from quadsweep.cli.errors import reports_bad_input
from quadsweep.errors import InputError

# The formats of quadsweep.dashboards.report.FORMATS, spelled here so that --help imports no library.
ReportFormat = Literal["md", "csv", "json", "html", "hiplot"]


@reports_bad_input
def report(
    out_dir: Path = typer.Argument(..., help="a sweep's output directory, or a folder of its records"),
    fmt: ReportFormat = typer.Option("md", "--format", help="output format"),
    out: Path | None = typer.Option(None, "--out", help="write here instead of printing"),
    compare_published: bool = typer.Option(False, help="the paper's published PID rows beside ours"),
    paper: bool = typer.Option(
        False, "--paper", help="the paper's own tables and figures, its published rows beside"
    ),
    test_seed: int | None = typer.Option(
        None, help="re-evaluate the selected checkpoints on this seed (--paper: 1000 unless given)"
    ),
    ci: float = typer.Option(0.95, "--ci", help="confidence level of the seed statistics' intervals"),
    bootstrap: int = typer.Option(2000, help="stratified-bootstrap resamples of those intervals"),
    bootstrap_seed: int = typer.Option(0, help="seed of the bootstrap draws (a report is reproducible)"),
) -> None:
    """The paper's tables from <out_dir>/sweep.duckdb."""
    from quadsweep.dashboards.report import write_report
    from quadsweep.dashboards.statistics import check_bootstrap
    from quadsweep.store.merge import readable_out

    out_dir = readable_out(out_dir)
    boot = check_bootstrap(ci, bootstrap, bootstrap_seed)
    text = write_report(out_dir, fmt, out, compare_published, test_seed, boot, paper)
    if out is None:
        typer.echo(text, nl=False)
    else:
        typer.echo(f"wrote {out}")


@reports_bad_input
def dashboard(
    out_dir: Path = typer.Argument(..., help="a sweep's output directory, or a folder of its records"),
    host: str = typer.Option("127.0.0.1", help="address to bind (loopback unless told otherwise)"),
    port: int = typer.Option(5005, help="port"),
) -> None:
    """A HiPlot session on the experiment database (read-only; works during a sweep)."""
    from quadsweep.dashboards.hiplot_app import create_app, dashboard_url
    from quadsweep.dashboards.tables import load_rows
    from quadsweep.store.merge import readable_out

    out_dir = readable_out(out_dir)
    load_rows(out_dir)
    app = create_app(out_dir)
    shown = "127.0.0.1" if host in ("0.0.0.0", "") else host
    typer.echo(f"open {dashboard_url(shown, port, out_dir)}")
    app.run(host=host, port=port, debug=False, use_reloader=False)


@reports_bad_input
def tensorboard(
    out_dir: Path = typer.Argument(..., help="a sweep's output directory"),
    host: str = typer.Option("127.0.0.1", help="address to bind (loopback unless told otherwise)"),
    port: int = typer.Option(6006, help="port"),
) -> None:
    """TensorBoard on every trial's training curves (episode reward, losses, evaluations);
    the same as ``tensorboard --logdir <out_dir>/trials``."""
    from quadsweep.store.outdir import OutDir

    trials = OutDir(out_dir).trials
    if not trials.is_dir():
        raise InputError(f"{out_dir}: no trials directory (run a sweep or `sweep train` first)")
    from tensorboard import program

    board = program.TensorBoard()
    board.configure(argv=[None, "--logdir", str(trials), "--host", host, "--port", str(port)])
    typer.echo(f"open {board.launch()}")
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        pass
