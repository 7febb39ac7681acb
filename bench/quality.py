"""Benchmark of training quality: a grid's recipes on several seeds, judged as a user should
judge them. For every recipe (a trial's spec but its seed), each seed's checkpoint is
selected by the report's rule (:data:`quadsweep.dashboards.tables.RULE`) on the stored evaluations
(the validation queries, eval seed 0) under the condition it was trained for, then measured
on fresh test queries (``--test-seed``, default 1000) under that condition and, for the
robustness comparison, under the others the grid tests. Printed per recipe: the median,
minimum and maximum over seeds of the three OK columns and chatter, the median
``train_wall_s`` (one core per trial), and whether the median reaches the target.

Usage: ``python -m bench.quality [--json] [--quick] [--grid grids/paper-level.yaml]
[--model paper|original] [--algo td3 ...] [--obs err3 ...] [--train-condition nominal ...]
[--seeds 5] [--workers W] [--out DIR] [--backend sb3|sbx] [--updates N]``; the last line is
one JSON object. ``--backend`` trains with the other backend, ``--updates N`` makes the
off-policy algorithms update N times every N steps (``train_freq``, ``gradient_steps``):
the backend comparison of docs/bill.md is three runs of
``docs/experiments/pruning-best-point/grid.yaml`` that differ in these only. ``--out`` keeps
(and resumes) the sweep; without it a temporary directory is used. ``--quick``: TD3 only,
2 seeds, a quarter of the steps.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import tempfile
from pathlib import Path

import yaml

from quadsweep.dashboards.tables import build_report
from quadsweep.env.conditions import Condition
from quadsweep.pipeline.algorithms import OFF_POLICY
from quadsweep.pipeline.evaluate import evaluate_controller
from quadsweep.pipeline.spec import TrialSpec
from quadsweep.pipeline.trial import checkpoint_controller
from quadsweep.store import schema as S
from quadsweep.store.database import open_readonly
from quadsweep.sweep.grid import parse_grid
from quadsweep.sweep.orchestrate import run_sweep

ROOT = Path(__file__).resolve().parents[1]
TARGET = {S.OK_RISE: 97.0, S.OK_OFFSET: 98.0, S.OK_OVERSHOOT: 96.0}  # the paper level, nominal
# The paper's best rows (OK rise, offset, overshoot), selected on its test queries.
PAPER_BEST = {"sac": (97.35, 99.54, 96.55), "ddpg": (99.05, 98.59, 98.21)}
OK = S.OK_COLUMNS
COLUMNS = (*OK, S.CHATTER)
SHORT = {S.OK_RISE: "rise", S.OK_OFFSET: "offset", S.OK_OVERSHOOT: "overshoot", S.CHATTER: "chatter"}


def load(
    path: Path,
    model: str | None,
    algos: list[str] | None,
    obs: list[str] | None,
    trained: list[str] | None,
    seeds: int | None,
    quick: bool,
    backend: str | None = None,
    updates: int | None = None,
) -> dict:
    """The grid as data, narrowed by the command line."""
    data = yaml.safe_load(path.read_text())
    if model:
        data["model"] = model
    if backend:
        data["backend"] = backend
    blocks = data["axes"] if isinstance(data["axes"], list) else [data["axes"]]
    if quick:
        algos, seeds = algos or ["td3"], seeds or 2
    kept = []
    for block in blocks:
        block = dict(block)
        if algos:
            block["algo"] = [a for a in block["algo"] if a in algos]
        if obs:
            block["obs"] = [o for o in block.get("obs", ["err3"]) if o in obs]
        if trained:
            block["train_condition"] = [c for c in block.get("train_condition", ["nominal"]) if c in trained]
        if seeds:
            block["seed"] = list(range(seeds))
        if block["algo"] and block.get("obs", True) and block.get("train_condition", True):
            kept.append(block)
    data["axes"] = kept
    if updates:
        hyper = data.setdefault("hyperparams", {})
        for algo in sorted({a for block in kept for a in block["algo"]} & set(OFF_POLICY)):
            hyper[algo] = {**hyper.get(algo, {}), "train_freq": updates, "gradient_steps": updates}
    if quick:
        steps = data["total_steps"]
        quarter = {a: s // 4 for a, s in steps.items()} if isinstance(steps, dict) else steps // 4
        data["total_steps"] = quarter
    data["name"] = f"{data['name']}-{data.get('model', 'paper')}" + ("-quick" if quick else "")
    return data


def on_test_queries(out: Path, row: dict, condition: Condition, seed: int) -> dict:
    """One stored checkpoint evaluated on the test queries under a condition."""
    spec = TrialSpec.from_stored({**json.loads(row["spec_json"]), "identity": row["trial_id"]})
    ctl = checkpoint_controller(out, spec, row["checkpoint_step"])
    ev = dataclasses.replace(spec.eval, eval_seed=seed)
    return evaluate_controller(ctl, ev, condition, spec.model).metrics


def spread(values: list[float]) -> dict:
    """The paper's median [min, max] over seeds, and rliable's IQM with its 95% stratified-
    bootstrap CI (quadsweep.dashboards.statistics: the report's own, seeded)."""
    from quadsweep.dashboards.statistics import iqm_ci

    iqm, lo, hi = iqm_ci(values)
    return {
        "median": statistics.median(values),
        "min": min(values),
        "max": max(values),
        "iqm": iqm,
        "iqm_ci": [lo, hi],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    parser.add_argument("--quick", action="store_true", help="TD3 only, 2 seeds, a quarter of the steps")
    parser.add_argument("--grid", type=Path, default=ROOT / "grids" / "paper-level.yaml")
    parser.add_argument("--model", choices=("paper", "original"), default=None)
    parser.add_argument("--algo", action="append", default=None, help="only these algorithms")
    parser.add_argument("--obs", action="append", default=None, help="only these observation sets")
    parser.add_argument(
        "--train-condition", action="append", default=None, help="only these training conditions"
    )
    parser.add_argument("--seeds", type=int, default=None, help="seeds 0..N-1 (default: the grid's)")
    parser.add_argument("--test-seed", type=int, default=1000)
    parser.add_argument("--out", type=Path, default=None, help="keep the sweep here (resumable)")
    parser.add_argument("--workers", type=int, default=None, help="trials at once (default: the grid's)")
    parser.add_argument("--backend", choices=("sb3", "sbx"), default=None, help="default: the grid's")
    parser.add_argument("--updates", type=int, default=None, help="off-policy: N updates every N steps")
    args = parser.parse_args()
    data = load(
        args.grid,
        args.model,
        args.algo,
        args.obs,
        args.train_condition,
        args.seeds,
        args.quick,
        args.backend,
        args.updates,
    )
    if args.workers:
        data.setdefault("resources", {})["workers"] = args.workers
    grid = parse_grid(data)
    with tempfile.TemporaryDirectory(prefix="qs-quality-", dir="/tmp") as tmp:
        out = (args.out or Path(tmp) / "sweep").resolve()
        run_sweep(grid, out, echo=lambda _: None)
        # Selection on the validation queries; the numbers below never come from them.
        # Only this grid's trials: an out dir may hold more (other seeds, other runs).
        ours = {t.trial_id for t in grid.trials}
        selected = [r for r in build_report(out).tables.get("selected_per_seed", []) if r["trial_id"] in ours]
        con = open_readonly(out)
        try:
            rel = con.execute("SELECT t.trial_id, t.spec_json, t.train_wall_s, t.train_cpu_s FROM trials t")
            trials = {r[0]: (r[1], r[2], r[3]) for r in rel.fetchall()}
        finally:
            con.close()
        conditions = grid.trials[0].eval.test_conditions if grid.trials else ()
        recipes: dict[str, dict] = {}
        for row in selected:
            spec_json, wall, cpu = trials[row["trial_id"]]
            full = {**row, "spec_json": spec_json}
            entry = recipes.setdefault(
                row["recipe"], {"walls": [], "cpus": [], "by_condition": {}, "trained": row["condition"]}
            )
            entry["walls"].append(wall)
            entry["cpus"].append(cpu)
            for cond in conditions:
                metrics = on_test_queries(out, full, cond, args.test_seed)
                entry["by_condition"].setdefault(cond.name, []).append(metrics)
    result: dict = {
        "grid": data["name"],
        "model": data.get("model", "paper"),
        "seeds": len({t.seed for t in grid.trials}),
        "test_seed": args.test_seed,
        "recipes": {},
    }
    for label, entry in recipes.items():
        summary: dict = {
            "seeds": len(entry["walls"]),
            "train_wall_s_median": statistics.median(entry["walls"]),
            # the whole trial's training CPU (checkpoint work excluded): the per-seed bill
            "train_cpu_s_median": round(statistics.median(entry["cpus"]), 1),
            "train_cpu_s_max": round(max(entry["cpus"]), 1),
        }
        raw = {
            cond: {c: spread([r[c] for r in rows]) for c in COLUMNS}
            for cond, rows in entry["by_condition"].items()
        }
        for cond, cols in raw.items():
            summary[cond] = {SHORT[c]: _rounded(v) for c, v in cols.items()}
            # each seed's three OK columns summed, then spread: bench/utd.py's OK sum
            sums = [sum(r[c] for c in OK) for r in entry["by_condition"][cond]]
            summary[cond]["ok_sum"] = _rounded(spread(sums))
        if entry["trained"] == "nominal" and "nominal" in raw:
            med = raw["nominal"]  # judged before rounding
            summary["reaches_target"] = all(med[c]["median"] >= t for c, t in TARGET.items())
            summary["reaches_paper_sac"] = all(
                med[c]["median"] >= v for c, v in zip(OK, PAPER_BEST["sac"], strict=True)
            )
            # the paper's best rows, SAC's and DDPG's: the better of the two in every column
            best = [max(rows) for rows in zip(*PAPER_BEST.values(), strict=True)]
            summary["reaches_paper_best"] = all(med[c]["median"] >= v for c, v in zip(OK, best, strict=True))
        result["recipes"][label] = summary
    if not args.json:
        _print_table(result)
    print(json.dumps(result))


def _rounded(d: dict) -> dict:
    def r(v):
        return round(v, 3 if abs(v) < 1 else 2)

    return {k: [r(x) for x in v] if isinstance(v, list) else r(v) for k, v in d.items()}


def _print_table(result: dict) -> None:
    print(f"{result['grid']}: test queries, eval seed {result['test_seed']}; median [min, max] over seeds")
    for label, s in result["recipes"].items():
        print(f"{label}  ({s['seeds']} seeds, median train_wall_s {s['train_wall_s_median']:.0f})")
        for cond, cols in s.items():
            if isinstance(cols, dict):
                cells = "  ".join(
                    f"{k} {v['median']:.2f} [{v['min']:.2f}, {v['max']:.2f}] IQM {v['iqm']:.2f}"
                    for k, v in cols.items()
                )
                print(f"  {cond:>14}: {cells}")


if __name__ == "__main__":
    main()
