"""``sweep export OUT DEST`` and ``sweep merge RECORD... --out DIR``: a sweep's portable
record, and out dirs built from records."""

from __future__ import annotations

from pathlib import Path

import typer

from quadsweep.cli.errors import reports_bad_input


@reports_bad_input
def export(
    out_dir: Path = typer.Argument(..., help="a sweep's output directory"),
    dest: Path = typer.Argument(..., help="the record to write (a name ending .record.zip)"),
    test_seed: int = typer.Option(1000, help="the test queries the reports are made on before export"),
) -> None:
    """A record of <out_dir>'s ended trials: rows, specs, the checkpoints its reports can select
    and their test evaluations; no pickle, no path of this machine."""
    from quadsweep.dashboards.export import export_record

    done = export_record(out_dir, dest, test_seed)
    s = done.record
    typer.echo(
        f"wrote {s.path}: {s.trials} trials, {s.checkpoints} checkpoints, "
        f"{s.test_evaluations} test evaluations, {s.bytes / 1e6:.2f} MB"
    )
    if s.left_out:
        typer.echo(
            "left out (not ended): " + ", ".join(f"{n} {state}" for state, n in sorted(s.left_out.items()))
        )
    if done.without_pid2:
        typer.echo(
            "note: no pid2 in this out dir; its networks were selected against no PID2. Merge the "
            "PIDs' record into it (sweep merge) and export again for the selection a study makes."
        )


@reports_bad_input
def merge(
    records: list[Path] = typer.Argument(..., help="records (*.record.zip), or folders of them"),
    out: Path = typer.Option(..., "--out", help="the out dir to build or extend"),
) -> None:
    """Build or extend an out dir from records; a damaged record or a trial whose rows differ
    is refused in one line, with nothing written."""
    from quadsweep.store.merge import merge as merge_records
    from quadsweep.store.merge import records_in
    from quadsweep.sweep.ownership import own_out_dir

    files = [f for r in records for f in (records_in(r) if r.is_dir() else [r])]
    s = merge_records(files, out, hold=own_out_dir)
    typer.echo(
        f"merged {s.records} record(s) into {out}: {s.trials} trials ({s.new_trials} new), "
        f"{s.files_written} files written"
    )
