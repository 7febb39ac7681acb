"""``sweep pid``: evaluate a PID baseline on seeded evaluation queries."""

from __future__ import annotations

import json

import numpy as np
import typer

from env.pid import make_controller
from env.queries import sample_queries
from env.rollout import rollout
from sweep.errors import reports_bad_input


@reports_bad_input
def pid(
    controller: str = typer.Option("pid2", help="pid1 or pid2"),
    episodes: int = typer.Option(100, help="number of 20 s evaluation episodes"),
    condition: str = typer.Option("nominal", help="nominal, motor_failure or wind"),
    model: str = typer.Option("paper", help="model preset: paper or original"),
    query_class: str = typer.Option("easy", help="easy, medium or hard"),
    seed: int = typer.Option(0, help="query and disturbance seed"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object"),
) -> None:
    """Run a PID over seeded queries and print its tracking figures."""
    queries = sample_queries(seed, episodes, query_class)
    trace = rollout(make_controller(controller), queries, condition, model, seed)
    err = np.abs(np.stack([trace.p, trace.q, trace.r], axis=-1) - trace.query)
    result = {
        "controller": controller,
        "condition": condition,
        "model": model,
        "episodes": episodes,
        "mean_abs_rate_error": float(err.mean()),
        "diverged": int(trace.diverged.sum()),
        "left_bounds": int(trace.left_bounds.sum()),
    }
    typer.echo(json.dumps(result) if as_json else "\n".join(f"{k}: {v}" for k, v in result.items()))
