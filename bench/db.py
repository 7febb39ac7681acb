"""The experiment database at study scale: a synthetic results tree built from one real
trial's files, then timed through the real ingest, report and dashboard paths.

The tree has ``--trials`` trials (default 320) of ``--checkpoints`` checkpoints (30), each
evaluated under 2 test conditions (nominal and motor failure): 19,200 evaluations and
5.76M episode rows at the defaults, the size of the paper's grid. Every file is a copy of
the source trial's (``--source DIR``: a trial's results directory; default: a small real
trial trained here) with its trial id and checkpoint step rewritten, so the rows are real
rows. ``--layout compacted`` (default): the trials have ended, each compacted into one
file per kind (quadsweep.store.results), as a finished study's are; ``per-checkpoint``: they are
all still running, a file per checkpoint (the slow case: about a millisecond per file).
Timed, each once (the machine may be shared; quote ratios within one run):
- ``full_ingest_s``: ``sweep ingest`` into a new database;
- ``noop_ingest_s``: the same again, nothing changed;
- ``checkpoint_ingest_s``: one more checkpoint of one trial, ingested as the sweep's driver
  does after each checkpoint (``ingest(out, trials=[id])``);
- ``report_cli_s``: the command ``sweep report --format json`` in a process of its own, its
  imports included (no test seed: the stored evaluations); ``report_s``: the same report in
  this process;
- ``dashboard_s``: the dashboard's rows (``dashboard_rows``) and its HiPlot experiment;
- ``db_mb`` against ``parquet_mb``.

Usage: ``python -m bench.db [--json] [--trials 320] [--checkpoints 30] [--source DIR]
[--out DIR] [--layout compacted|per-checkpoint] [--seeds]``; the last line is one JSON object.
``--seeds``: the trials are one recipe's over as many seeds, the shape of a held-out seed
study (1 recipe x 320 seeds x 30 checkpoints x 2 conditions), whose report computes the seed
statistics (rliable's IQM, its bootstrap CI, the probability of improvement).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from quadsweep.dashboards.hiplot_app import build_experiment, dashboard_rows
from quadsweep.dashboards.report import write_report
from quadsweep.pipeline.spec import EvalSpec, TrialSpec
from quadsweep.pipeline.trial import run_trial
from quadsweep.store import results as R
from quadsweep.store.database import db_path, ingest

CONDITIONS = ("nominal", "motor_failure")


def source_trial(tmp: Path) -> Path:
    """A real trial's results directory: TD3 16x16, 2 checkpoints, nominal and motor failure."""
    spec = TrialSpec(
        algo="td3",
        layers=(16, 16),
        total_steps=2000,
        checkpoints=2,
        hyperparams={"learning_starts": 200},
        eval=EvalSpec(queries=100, test_conditions=CONDITIONS),
    )
    run_trial(spec, tmp, raise_errors=True)
    run_trial(TrialSpec(algo="pid2", eval=spec.eval), tmp, raise_errors=True)
    return tmp / "results" / spec.trial_id


def _rewrite(table: pa.Table, trial_id: str, step: int | None = None) -> pa.Table:
    table = table.set_column(
        table.schema.get_field_index("trial_id"), "trial_id", pa.array([trial_id] * len(table))
    )
    if step is not None:
        i = table.schema.get_field_index("checkpoint_step")
        table = table.set_column(i, "checkpoint_step", pa.array([step] * len(table), pa.int64()))
    return table


def first_checkpoint(source: Path, kind: str) -> pa.Table:
    """The rows of the source trial's first checkpoint, of one kind."""
    table = R.read_metric_table(source.parent.parent, source.name, kind)
    first = min(table["checkpoint_step"].to_pylist())
    return table.filter(pc.equal(table["checkpoint_step"], first))


def _as_seed(row: pa.Table, seed: int) -> pa.Table:
    """A trial row as the same recipe's trial of another seed (its seed and its spec's)."""
    spec = json.loads(row["spec_json"][0].as_py())
    spec["seed"] = seed
    row = row.set_column(row.schema.get_field_index("seed"), "seed", pa.array([seed], pa.int64()))
    i = row.schema.get_field_index("spec_json")
    return row.set_column(i, "spec_json", pa.array([json.dumps(spec, sort_keys=True)]))


def synthesise(
    source: Path, out: Path, trials: int, checkpoints: int, layout: str, seeds: bool = False
) -> None:
    """``trials`` copies of the source trial, each with ``checkpoints`` checkpoints, ended
    (compacted, as a study's trials are once they end) or running (a file per checkpoint);
    ``seeds``: each copy is the same recipe's trial of seed n (a held-out seed study)."""
    evaluations = first_checkpoint(source, "evaluations")
    episodes = first_checkpoint(source, "episodes")
    trial = pq.read_table(source / "trial.parquet")
    hyper = pq.read_table(source / "hyperparams.parquet")
    for n in range(trials):
        trial_id = f"synthetic{n:05d}"
        d = out / "results" / trial_id
        d.mkdir(parents=True, exist_ok=True)
        row = _rewrite(trial, trial_id)
        status = "completed" if layout == "compacted" else "running"
        row = row.set_column(row.schema.get_field_index("status"), "status", pa.array([status]))
        if seeds:
            row = _as_seed(row, n)
        pq.write_table(row, d / "trial.parquet")
        pq.write_table(_rewrite(hyper, trial_id), d / "hyperparams.parquet")
        for k in range(1, checkpoints + 1):
            pq.write_table(_rewrite(episodes, trial_id, 1000 * k), d / f"episodes_{1000 * k}.parquet")
            pq.write_table(_rewrite(evaluations, trial_id, 1000 * k), d / f"evaluations_{1000 * k}.parquet")
        if layout == "compacted":
            R.compact(out, trial_id)  # what an ending trial does
    # the PID2 row the report compares with, as a trial of its own
    pid = next(p for p in source.parent.iterdir() if p != source)
    shutil.copytree(pid, out / "results" / pid.name)


def timed(fn) -> tuple[float, object]:
    t0 = time.perf_counter()
    value = fn()
    return time.perf_counter() - t0, value


def size_mb(paths) -> float:
    return round(sum(p.stat().st_size for p in paths) / 2**20, 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    parser.add_argument("--trials", type=int, default=320)
    parser.add_argument("--checkpoints", type=int, default=30)
    parser.add_argument("--source", type=Path, default=None, help="a real trial's results directory")
    parser.add_argument("--out", type=Path, default=None, help="build the tree here (kept)")
    parser.add_argument(
        "--layout",
        choices=("compacted", "per-checkpoint"),
        default="compacted",
        help="ended trials (a study's tree) or running ones (a file per checkpoint)",
    )
    parser.add_argument(
        "--seeds",
        action="store_true",
        help="one recipe over --trials seeds (a held-out seed study: the report's seed statistics)",
    )
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="qs-db-", dir="/tmp") as tmp:
        source = args.source or source_trial(Path(tmp) / "source")
        out = (args.out or Path(tmp) / "study").resolve()
        if out.exists():
            shutil.rmtree(out)
        build_s, _ = timed(
            lambda: synthesise(source, out, args.trials, args.checkpoints, args.layout, args.seeds)
        )
        result: dict = {
            "trials": args.trials,
            "checkpoints": args.checkpoints,
            "layout": args.layout,
            "shape": "one recipe x seeds" if args.seeds else "copies of one trial",
            "build_s": round(build_s, 1),
        }
        full_s, summary = timed(lambda: ingest(out))
        result.update(
            evaluations=summary.evaluations, episodes=summary.episodes, full_ingest_s=round(full_s, 2)
        )
        result["noop_ingest_s"] = round(timed(lambda: ingest(out))[0], 3)
        d = out / "results" / "synthetic00000"
        step = 1000 * (args.checkpoints + 1)
        for kind in ("episodes", "evaluations"):
            table = first_checkpoint(d, kind)
            pq.write_table(_rewrite(table, "synthetic00000", step), d / f".{kind}.tmp")
            (d / f".{kind}.tmp").replace(d / f"{kind}_{step}.parquet")
        result["checkpoint_ingest_s"] = round(timed(lambda: ingest(out, trials=["synthetic00000"]))[0], 3)
        cli = [sys.executable, "-m", "quadsweep", "report", str(out), "--format", "json"]
        run = lambda: subprocess.run(cli, check=True, capture_output=True)  # noqa: E731
        result["report_cli_s"] = round(timed(run)[0], 2)  # the command, its imports included
        result["report_s"] = round(timed(lambda: write_report(out, "json", None))[0], 2)
        result["dashboard_s"] = round(timed(lambda: build_experiment(out))[0], 2)
        result["dashboard_rows"] = len(dashboard_rows(out)[0])
        parquet = [p for p in (out / "results").rglob("*.parquet")]
        result["parquet_mb"] = size_mb(parquet)
        result["db_mb"] = size_mb([db_path(out)])
    print(json.dumps(result))


if __name__ == "__main__":
    main()
