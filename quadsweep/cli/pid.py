"""``sweep pid``: evaluate the PID baselines on seeded queries with the STL observers."""

from __future__ import annotations

import json

import typer

from quadsweep.cli.errors import reports_bad_input


@reports_bad_input
def pid(
    controller: list[str] = typer.Option([], help="pid1 or pid2 (repeatable; default: both)"),
    episodes: int = typer.Option(100, help="number of 20 s evaluation episodes"),
    condition: str = typer.Option("nominal", help="nominal, motor_failure or wind"),
    severity: float | None = typer.Option(None, help="condition severity (default: the model's)"),
    model: str = typer.Option("paper", help="model preset: paper or original"),
    query_class: str = typer.Option("easy", help="easy, medium or hard"),
    stl_preset: str = typer.Option("published", help="STL parameters: published or paper-text"),
    seed: int = typer.Option(0, help="query and disturbance seed"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object per controller"),
) -> None:
    """Run PIDs over seeded queries and print the paper's table columns."""
    from quadsweep.pipeline.evaluate import evaluate_pid
    from quadsweep.pipeline.spec import BASELINES
    from quadsweep.store import schema as S

    controller = controller or list(BASELINES)
    rows = [
        evaluate_pid(c, episodes, condition, model, query_class, seed, stl_preset, severity)
        for c in controller
    ]
    if as_json:
        for row in rows:
            typer.echo(json.dumps(row))
        return
    typer.echo(
        f"{episodes} episodes, condition {condition} (severity {rows[0]['severity']:g}), "
        f"model {model}, seed {seed}"
    )
    typer.echo(f"{'controller':<11}" + "".join(f"{h:>9}" for h in S.METRIC_HEADERS))
    for row in rows:
        typer.echo(f"{row['controller']:<11}" + "".join(f"{row[c]:>9.2f}" for c in S.METRICS))
