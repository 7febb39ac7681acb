"""``sweep stl``: evaluate formulas and spec files on trace files; run the observers."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from quadsweep.cli.errors import reports_bad_input
from quadsweep.errors import InputError

if TYPE_CHECKING:
    import numpy as np

app = typer.Typer(no_args_is_help=True, add_completion=False, help="Robust STL with aggregates.")


def parse_params(items: list[str]) -> dict[str, float]:
    """``k=v`` pairs into a dict of floats; a ValueError names the bad item."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        try:
            if not sep or not key.strip():
                raise ValueError
            out[key.strip()] = float(value)
        except ValueError:
            raise InputError(f"--param {item!r}: expected NAME=NUMBER") from None
    return out


def _print_columns(columns: dict[str, np.ndarray], as_json: bool) -> None:
    if as_json:
        typer.echo(json.dumps({k: v.tolist() for k, v in columns.items()}))
        return
    names = list(columns)
    typer.echo("\t".join(names))
    for row in zip(*(columns[n].tolist() for n in names), strict=True):
        typer.echo("\t".join(str(v).lower() if isinstance(v, bool) else f"{v:.10g}" for v in row))


@app.command("eval")
@reports_bad_input
def eval_command(
    formula_or_spec: str = typer.Argument(..., help="a formula, or a .stl spec file"),
    trace: Path = typer.Option(..., help="trace file: CSV (t, then one column per signal) or Parquet"),
    robust: bool = typer.Option(False, "--robust", help="robust semantics for formulas"),
    param: list[str] = typer.Option([], help="NAME=VALUE: a spec parameter or formula constant"),
    as_json: bool = typer.Option(False, "--json", help='print {"t": [...], "<name>": [...]}'),
) -> None:
    """The value of a formula or term (or of each export of a spec) at every trace sample."""
    from quadsweep.cli.tracefile import read_trace_file
    from quadsweep.stl.fast import CompiledSpec
    from quadsweep.stl.parser import load_spec, parse_formula
    from quadsweep.stl.signals import TraceBatch

    params = parse_params(param)
    columns = read_trace_file(trace)
    t = columns.pop("t")
    path = Path(formula_or_spec)
    if path.suffix == ".stl" or path.is_file():
        spec = load_spec(path, params)
        exports = spec.exports
    else:
        exports = {"value": parse_formula(formula_or_spec, set(columns), params)}
    values = CompiledSpec(exports, robust=robust).evaluate(TraceBatch(t, columns))
    _print_columns({"t": t, **{k: v[0] for k, v in values.items()}}, as_json)


@app.command("observe")
@reports_bad_input
def observe_command(
    trace: Path = typer.Option(..., help="trace with columns t, p, q, r (and query_p, ...)"),
    queries: Path | None = typer.Option(None, help="query breakpoints t, query_p, query_q, query_r"),
    preset: str = typer.Option("published", help="published or paper-text"),
    param: list[str] = typer.Option([], help="NAME=VALUE overrides (eps, T1, T, d, alpha, ...)"),
    as_json: bool = typer.Option(False, "--json", help='print {"p": {...}, "q": {...}, "r": {...}}'),
) -> None:
    """Per-axis statistics of the paper's overshoot, offset and rising-time observers."""
    import numpy as np

    from quadsweep.cli.tracefile import read_trace_file, resample_query_breakpoints
    from quadsweep.stl.observers import AXES, STAT_NAMES, observe

    columns = read_trace_file(trace)
    t = columns["t"]
    if queries is not None:
        columns.update(resample_query_breakpoints(queries, t))
    needed = [*AXES, *(f"query_{a}" for a in AXES)]
    missing = [c for c in needed if c not in columns]
    if missing:
        raise InputError(f"trace {trace}: missing column(s) {', '.join(missing)}")
    rates = np.stack([columns[a] for a in AXES], axis=-1)[None]
    query = np.stack([columns[f"query_{a}"] for a in AXES], axis=-1)[None]
    rows = observe(t, rates, query, preset, parse_params(param))

    def value(name: str, i: int):
        v = rows[name][i]
        if isinstance(v, np.integer):
            return int(v)
        return None if math.isnan(v) else round(float(v), 6)

    result = {a: {name: value(name, i) for name in STAT_NAMES} for i, a in enumerate(AXES)}
    if as_json:
        typer.echo(json.dumps(result))
        return
    typer.echo(f"{'statistic':<24}" + "".join(f"{a:>12}" for a in AXES))
    for name in STAT_NAMES:
        cells = "".join(f"{'-' if result[a][name] is None else result[a][name]:>12}" for a in AXES)
        typer.echo(f"{name:<24}{cells}")
