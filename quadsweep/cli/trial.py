"""``sweep train``, ``sweep evaluate`` and ``sweep ingest``: one trial, one controller, one database."""

from __future__ import annotations

import json
import time
from pathlib import Path

import typer

from quadsweep.cli.errors import reports_bad_input
from quadsweep.errors import InputError


def _read_yaml(path: Path) -> dict:
    import yaml

    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise InputError(f"{path}: not valid YAML ({exc})") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a mapping of trial fields")
    return data


def _layers(text: str) -> list[int]:
    try:
        return [int(w) for w in text.replace("x", ",").split(",") if w.strip()]
    except ValueError:
        raise InputError(f"--layers {text!r}: expected widths like 32,32 or 32x32") from None


def _trial_spec(data: dict, flags: dict, layers: str | None, queries: int | None, tests: list[str]):
    """The trial a config file and the flags over it describe."""
    from quadsweep.pipeline.spec import TrialSpec

    data = {**data, **{k: v for k, v in flags.items() if v is not None}}
    if layers is not None:
        data["layers"] = _layers(layers)
    ev = dict(data.pop("eval", {}) or {})
    if queries is not None:
        ev["queries"] = queries
    if tests:
        ev["test_conditions"] = tests
    if "algo" not in data:
        raise InputError("algo: missing; give --algo or an algo field in --config")
    return TrialSpec.from_dict({**data, "eval": ev})


@reports_bad_input
def train_command(
    config: Path | None = typer.Option(None, help="YAML with trial fields (flags override it)"),
    algo: str | None = typer.Option(
        None, help="sac, td3, ddpg, ppo; crossq, tqc, droq on backend sbx (or pid1, pid2: no training)"
    ),
    layers: str | None = typer.Option(None, help="hidden layer widths, e.g. 32,32"),
    obs: str | None = typer.Option(
        None, help="a base set (err3, rates_err6, ...) then +features: err3+wind+failure"
    ),
    train_condition: str | None = typer.Option(None, help="nominal, motor_failure or wind"),
    train_severity: float | None = typer.Option(
        None, help="severity of the training condition (default: the model's)"
    ),
    model: str | None = typer.Option(None, help="model preset: paper or original"),
    backend: str | None = typer.Option(None, help="sb3 (torch, default) or sbx (JAX; the sbx extra)"),
    total_steps: int | None = typer.Option(None, help="training steps"),
    checkpoints: int | None = typer.Option(None, help="number of checkpoints"),
    seed: int | None = typer.Option(None, help="training seed"),
    queries: int | None = typer.Option(None, help="evaluation queries per checkpoint"),
    test_condition: list[str] = typer.Option(
        [], help="test condition, e.g. wind or wind@1.5 (a severity; repeatable)"
    ),
    out: Path = typer.Option(Path("runs/trial"), help="output directory"),
    threads: int = typer.Option(1, help="torch threads for this trial"),
    save_traces: bool = typer.Option(False, "--save-traces", help="also write every checkpoint's traces"),
) -> None:
    """Run one trial (train, checkpoint, evaluate, write rows) and ingest it."""
    from quadsweep.pipeline.trial import run_trial
    from quadsweep.store.database import db_path, ingest

    flags = {"algo": algo, "obs": obs, "train_condition": train_condition, "train_severity": train_severity,
             "model": model, "backend": backend, "total_steps": total_steps, "checkpoints": checkpoints,
             "seed": seed}  # fmt: skip
    spec = _trial_spec(_read_yaml(config) if config else {}, flags, layers, queries, test_condition)
    typer.echo(f"trial {spec.trial_id}: {spec.algo} {spec.layers_text() or '-'} -> {out}")
    result = run_trial(spec, out, threads=threads, save_traces="all" if save_traces else ())
    summary = ingest(out)
    typer.echo(
        f"{result.status}: {result.checkpoints} checkpoint(s), {result.steps_per_s:.0f} steps/s; "
        f"database {db_path(out)}: {summary.evaluations} evaluations"
    )
    if result.status != "completed":
        typer.echo(f"error: {result.error}", err=True)
        raise typer.Exit(1)


@reports_bad_input
def evaluate_command(
    controller: str = typer.Option(..., help="pid1, pid2 or the path of an SB3 checkpoint zip"),
    condition: str = typer.Option("nominal", help="nominal, motor_failure or wind"),
    severity: float | None = typer.Option(
        None, help="condition severity: wind peak gust m/s, motor_failure loss (default: the model's)"
    ),
    queries: int = typer.Option(100, help="number of 20 s queries"),
    query_class: str = typer.Option("easy", help="easy, medium or hard"),
    seed: int = typer.Option(0, help="evaluation seed (queries and disturbances)"),
    model: str = typer.Option("paper", help="model preset: paper or original"),
    stl_preset: str = typer.Option("published", help="published or paper-text"),
    obs: str | None = typer.Option(None, help="observation set of a checkpoint (default: its trial's)"),
    train_condition: str | None = typer.Option(None, help="condition the checkpoint was trained under"),
    allocation: str | None = typer.Option(
        None, help="mixer or desaturate: how the commands reach the motors (default: the trial's, else mixer)"
    ),
    query_file: Path | None = typer.Option(
        None, help="replay one episode: a worst case written by sweep falsify (its own condition)"
    ),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object"),
) -> None:
    """Evaluate one controller on seeded queries and print the paper's columns (or replay a
    falsification's worst case with --query-file and print its clause margins)."""
    t0 = time.perf_counter()
    from quadsweep.pipeline.evaluate import evaluate_once
    from quadsweep.pipeline.named_controller import resolve_controller

    ctl = resolve_controller(controller, obs, train_condition, model, allocation)
    if query_file is not None:
        return _replay(ctl, controller, query_file, stl_preset, as_json, t0)
    ev = evaluate_once(ctl, queries, condition, model, query_class, seed, stl_preset, severity)
    timing = {
        "simulate_s": ev.metrics["simulate_s"],
        "stl_s": ev.metrics["stl_s"],
        "total_s": time.perf_counter() - t0,
    }
    _print_evaluation(
        controller, condition, ev.metrics, timing, f"{queries} queries, seed {seed}, model {model}", as_json
    )


def _print_evaluation(
    controller: str, condition: str, measured: dict, timing: dict, about: str, as_json: bool
) -> None:
    """The paper's columns of one evaluation, as text or one JSON object."""
    from quadsweep.store import schema as S

    metrics = {m: measured[m] for m in S.TABLE_METRICS}
    if as_json:
        found = {"controller": controller, "condition": condition, "severity": measured[S.SEVERITY]}
        typer.echo(json.dumps({**found, "metrics": metrics, "timing": timing}))
        return
    typer.echo(f"{controller} under {condition} (severity {measured[S.SEVERITY]:g}; {about})")
    for name, value in metrics.items():
        typer.echo(f"  {name:<14}{value:10.4f}" if name == S.CHATTER else f"  {name:<14}{value:10.2f}")
    typer.echo(f"  stl_score     {measured[S.STL_SCORE]:10.2f}")
    typer.echo("  " + ", ".join(f"{k} {v:.3f}" for k, v in timing.items()))


def _replay(ctl, source: str, path: Path, stl_preset: str, as_json: bool, t0: float) -> None:
    """Judge a worst-case file's episode again and print its margins per axis and clause."""
    from quadsweep.pipeline.worst_case_file import replay
    from quadsweep.stl.observers import CLAUSES

    space, judged = replay(ctl, path, stl_preset)
    margins = judged.margins[0]
    result = {
        "controller": source,
        "condition": space.condition,
        "severity": space.severity,
        "robustness": float(margins.min()),
        "margins": {a: dict(zip(CLAUSES, map(float, margins[i]), strict=True)) for i, a in enumerate("pqr")},
        "total_s": time.perf_counter() - t0,
    }
    if as_json:
        typer.echo(json.dumps(result))
        return
    typer.echo(f"{source} on {path} ({space.condition}, severity {space.severity:g}, model {space.model})")
    typer.echo("  axis " + "".join(f"{c:>12}" for c in CLAUSES) + "  (margins, rad/s; < 0 violates)")
    for i, a in enumerate("pqr"):
        typer.echo(f"  {a:<5}" + "".join(f"{m:12.6f}" for m in margins[i]))
    typer.echo(f"  robustness (the smallest) {result['robustness']:.9f}")


@reports_bad_input
def ingest_command(
    out: Path = typer.Argument(..., help="a sweep or trial output directory"),
    rebuild: bool = typer.Option(
        False, "--rebuild", help="write a new, compact database from every file, then swap it in"
    ),
) -> None:
    """Bring <out>/sweep.duckdb up to date with the Parquet results (idempotent)."""
    from quadsweep.store import database
    from quadsweep.store.outdir import OutDir

    if not OutDir(out).results.is_dir():
        raise InputError(f"{out}: no results directory to ingest")
    s = database.rebuild(out) if rebuild else database.ingest(out)
    for damage in s.damaged:
        typer.echo(f"{damage.line()}; left out (`sweep run` re-creates it)", err=True)
    typer.echo(
        f"{database.db_path(out)}: {s.trials} trials ({s.changed} updated), "
        f"{s.evaluations} evaluations, {s.episodes} episode rows"
    )
