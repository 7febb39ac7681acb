"""``sweep status DIR [--json] [--watch]``: where a sweep stands, read from disk alone."""

from __future__ import annotations

import json
import time
from pathlib import Path

import typer

from quadsweep.cli.errors import reports_bad_input
from quadsweep.errors import InputError


@reports_bad_input
def status(
    out_dir: Path = typer.Argument(
        ..., help="a sweep's (or a trial's) output directory, or a folder of its records"
    ),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object"),
    watch: bool = typer.Option(False, "--watch", help="refresh every --every seconds until Ctrl-C"),
    every: float = typer.Option(2.0, help="refresh period of --watch (s)"),
) -> None:
    """Trials by state; the running ones with their last checkpoint, stl_score and steps/s; the ETA."""
    from quadsweep.store.merge import readable_out
    from quadsweep.sweep.status import SweepStatus, read_status, status_json, status_lines

    given, out_dir = out_dir, readable_out(out_dir)

    def read() -> SweepStatus:  # a folder of records is named as the user named it, not its merge
        found = read_status(out_dir)
        return found if out_dir == given else found._replace(name=f"{given.name} (records)", out=given)

    if every <= 0:
        raise InputError(f"--every: expected a positive period, got {every}")
    if as_json:
        typer.echo(json.dumps(status_json(read())))
        return
    if not watch:
        typer.echo("\n".join(status_lines(read())))
        return
    from rich.console import Console
    from rich.live import Live
    from rich.text import Text

    console = Console()
    with Live(console=console, auto_refresh=False) as live:
        try:
            while True:
                live.update(Text("\n".join(status_lines(read()))), refresh=True)
                time.sleep(every)
        except KeyboardInterrupt:
            pass
