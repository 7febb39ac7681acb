"""``python -m quadsweep``: the ``sweep`` command line."""

from quadsweep.cli.app import app

app(prog_name="sweep")
