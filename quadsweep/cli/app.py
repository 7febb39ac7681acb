"""The ``sweep`` command line: thin commands over every layer."""

from __future__ import annotations

import typer

from quadsweep.cli import checkpoint as checkpoint_command
from quadsweep.cli import export as export_command
from quadsweep.cli import falsify as falsify_command
from quadsweep.cli import firmware as firmware_command
from quadsweep.cli import pid as pid_command
from quadsweep.cli import report as report_command
from quadsweep.cli import run as run_command
from quadsweep.cli import sql as sql_command
from quadsweep.cli import status as status_command
from quadsweep.cli import stl as stl_command
from quadsweep.cli import trial as trial_command
from quadsweep.cli import verify as verify_command

app = typer.Typer(
    no_args_is_help=True,
    add_completion=True,
    pretty_exceptions_enable=False,
    help="quadsweep: RL attitude controllers for the Crazyflie, judged by robust STL.",
)
app.command("run")(run_command.run)
app.command("status")(status_command.status)
app.command("report")(report_command.report)
app.command("dashboard")(report_command.dashboard)
app.command("tensorboard")(report_command.tensorboard)
app.command("pid")(pid_command.pid)
app.command("sql")(sql_command.sql)
app.command("export")(export_command.export)
app.command("merge")(export_command.merge)
app.command("export-c")(firmware_command.export_c)
app.add_typer(stl_command.app, name="stl")
app.command("train")(trial_command.train_command)
app.command("evaluate")(trial_command.evaluate_command)
app.command("ingest")(trial_command.ingest_command)
app.command("falsify")(falsify_command.falsify)
app.add_typer(checkpoint_command.app, name="checkpoint")
app.command("verify")(verify_command.verify)


@app.callback()
def main() -> None:
    """quadsweep: RL attitude controllers for the Crazyflie, judged by robust STL."""


if __name__ == "__main__":
    app()
