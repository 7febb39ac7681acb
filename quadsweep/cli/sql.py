"""``sweep sql OUT_DIR "SELECT ..."``: one read-only query on a sweep's database, printed as
a table (or CSV, or JSON lines); DuckDB's own command-line tool is not needed."""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path
from typing import Annotated, Literal

import typer

from quadsweep.cli.errors import reports_bad_input

Format = Literal["table", "csv", "json"]


@reports_bad_input
def sql(
    out_dir: Annotated[Path, typer.Argument(help="a sweep's output directory, or a folder of its records")],
    query: Annotated[str, typer.Argument(help="one SQL statement (the database is opened read-only)")],
    fmt: Annotated[Format, typer.Option("--format", help="table, csv or json (one object a line)")] = "table",
) -> None:
    """Run one read-only SQL query on <out_dir>/sweep.duckdb (tables: docs/reference/database.md)."""
    import duckdb

    from quadsweep.errors import InputError
    from quadsweep.store.database import open_readonly
    from quadsweep.store.merge import readable_out

    con = open_readonly(readable_out(out_dir))
    try:
        try:
            rel = con.execute(query)
        except duckdb.Error as exc:
            raise InputError(f"query: {str(exc).splitlines()[0]}") from None
        names = [d[0] for d in rel.description] if rel.description else []
        rows = rel.fetchall()
    finally:
        con.close()
    if fmt == "csv":
        writer = csv.writer(sys.stdout, lineterminator="\n")
        writer.writerow(names)
        writer.writerows(rows)
        return
    if fmt == "json":
        for row in rows:
            typer.echo(json.dumps(dict(zip(names, row, strict=True)), default=str))
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(*names)
    for row in rows:
        table.add_row(*(f"{v:.4g}" if isinstance(v, float) else str(v) for v in row))
    Console().print(table)
