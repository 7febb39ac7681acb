"""Benchmark of falsification (``quadsweep.pipeline.falsify``) and of cross-axis coupling.

For PID2 and a paper-level network (a TD3 checkpoint of ``grids/paper-level.yaml``'s
recipe: ``--network PATH.zip``, or trained here for seed 0 and selected on its validation
queries), nominal and under wind:
- ``cma`` and ``random`` at the same budget (default 2,000) on search seeds 0..4: each
  search's worst robustness (rad/s), the median per optimizer, and in how many seeds CMA-ES
  went lower; the seconds per search (one core; the machine may be shared);
- the worst of the 100 random test queries (seed 1000) under the same objective, beside the
  worst case found, CMA-ES's with ``min_step`` 0 (changes under the spec's d allowed, as the
  sampler allows them), and the OK rise on the test queries;
- the largest gap between a search's reported worst robustness and its replay from the
  worst-case file (``sweep evaluate --query-file`` reads the same file).

With ``--sweep DIR`` (a sweep's out dir with its checkpoints), it also measures every
checkpoint's coupling and gives its Spearman correlation with the share of overshoot and
offset violations (100 - OK) under nominal: whether coupling explains the "spikes".

Usage: ``python -m bench.falsify [--json] [--network PATH.zip] [--budget 2000] [--seeds 5]
[--sweep DIR [--coupling-only]] [--out DIR]``; the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from quadsweep.env.pid import make_controller
from quadsweep.pipeline.coupling import coupling_metrics
from quadsweep.pipeline.evaluate import evaluate_once
from quadsweep.pipeline.falsify import falsify, objective_of, search_space
from quadsweep.pipeline.spec import TrialSpec
from quadsweep.pipeline.trial import checkpoint_controller, run_trial
from quadsweep.pipeline.trial_state import stored_reports
from quadsweep.pipeline.worst_case_file import replay, worst_case_dict, write_worst_case
from quadsweep.stl.observers import CLAUSES, plateau_margins
from quadsweep.store import schema as S
from quadsweep.store.database import read_rows
from quadsweep.sweep.grid import load_grid

ROOT = Path(__file__).resolve().parents[1]
CONDITIONS = ("nominal", "wind")


def paper_level_network(out: Path) -> Path:
    """Train the recipe's TD3 for seed 0 (as grids/paper-level.yaml has it) and return the
    checkpoint with the best validation STL score, nominal."""
    spec = next(s for s in load_grid(ROOT / "grids" / "paper-level.yaml").trials if s.algo == "td3")
    spec = TrialSpec.from_dict({**json.loads(spec.canonical()), "seed": 0})
    run_trial(spec, out, raise_errors=True)
    step = max(stored_reports(out, spec), key=lambda r: r[1]["nominal"][S.STL_SCORE])[0]
    return out / "trials" / spec.trial_id / "checkpoints" / f"step_{step}.zip"


def worst_of_test_queries(controller, condition: str) -> tuple[float, float]:
    """(the lowest objective over the 100 test queries, their OK rise)."""
    ev = evaluate_once(controller, 100, condition, "paper", seed=1000)
    tr = ev.trace
    margins = plateau_margins(tr.t, np.stack([tr.p, tr.q, tr.r], axis=-1), tr.query)
    return float(objective_of(margins, "all").min()), ev.metrics[S.OK_RISE]


def compare(controller, condition: str, budget: int, seeds: int, tmp: Path) -> dict:
    space = search_space("easy", condition)
    found: dict[str, list[float]] = {"cma": [], "random": []}
    seconds: dict[str, list[float]] = {"cma": [], "random": []}
    violating: dict[str, list[int]] = {"cma": [], "random": []}
    clauses: dict[str, list[str]] = {"cma": [], "random": []}
    replay_gap = 0.0
    for seed in range(seeds):
        for optimizer in found:
            res = falsify(controller, space, budget, optimizer, seed)
            found[optimizer].append(res.worst_value)
            clauses[optimizer].append(f"{CLAUSES[res.worst_clause]} {'pqr'[res.worst_axis]}")
            seconds[optimizer].append(res.search_s)
            violating[optimizer].append(res.violating)
            path = tmp / f"{condition}_{optimizer}_{seed}.json"
            write_worst_case(path, worst_case_dict(space, res.worst))
            _, judged = replay(controller, path)
            replay_gap = max(replay_gap, abs(float(objective_of(judged.margins, "all")[0]) - res.worst_value))
    test_worst, ok_rise = worst_of_test_queries(controller, condition)
    every_step = [
        falsify(controller, search_space("easy", condition, min_step=0.0), budget, "cma", s)
        for s in range(seeds)
    ]
    wins = sum(c < r for c, r in zip(found["cma"], found["random"], strict=True))
    return {
        "worst": {k: [round(v, 5) for v in vs] for k, vs in found.items()},
        "median": {k: round(statistics.median(vs), 5) for k, vs in found.items()},
        "cma_lower_in": f"{wins}/{seeds}",
        "search_s_median": {k: round(statistics.median(vs), 1) for k, vs in seconds.items()},
        "violating_median": {k: statistics.median(vs) for k, vs in violating.items()},
        "worst_clauses": {k: v for k, v in clauses.items()},
        "cma_min_step_0_median": round(statistics.median(r.worst_value for r in every_step), 5),
        "worst_of_100_test_queries": round(test_worst, 5),
        "ok_rise_on_test_queries": round(ok_rise, 2),
        "replay_max_gap": replay_gap,
    }


def spearman(a: list[float], b: list[float]) -> float:
    ra, rb = (np.argsort(np.argsort(x)).astype(float) for x in (a, b))
    return float(np.corrcoef(ra, rb)[0, 1])


def coupling_study(sweep: Path) -> dict:
    """Every nominal evaluation of the sweep's networks: coupling against the violation shares."""
    rows = read_rows(
        sweep,
        "SELECT e.*, t.spec_json, t.algo FROM evaluations e JOIN trials t USING (trial_id) "
        "WHERE e.test_condition = 'nominal' AND t.algo NOT IN ('pid1', 'pid2')",
    )
    xmax, xmean, ovs, off, steps, fraction = [], [], [], [], [], []
    t0 = time.perf_counter()
    for r in rows:
        spec = TrialSpec.from_stored(json.loads(r["spec_json"]))
        m = coupling_metrics(
            checkpoint_controller(sweep, spec, r["checkpoint_step"]), spec.eval.query_class, spec.model
        )
        xmax.append(m[S.XCOUPLE_MAX])
        xmean.append(m[S.XCOUPLE_MEAN])
        ovs.append(100 - r[S.OK_OVERSHOOT])
        off.append(100 - r[S.OK_OFFSET])
        steps.append(r["checkpoint_step"])
        fraction.append(r["checkpoint_step"] / spec.total_steps)
    late = [i for i, f in enumerate(fraction) if f > 0.5]

    def within_step(y):  # across trials at the same checkpoint: training progress held fixed
        groups = {}
        for i, s in enumerate(steps):
            groups.setdefault(s, []).append(i)
        rhos = [spearman([xmax[i] for i in g], [y[i] for i in g]) for g in groups.values() if len(g) >= 4]
        rhos = [r for r in rhos if r == r]
        return round(statistics.median(rhos), 3) if rhos else None

    return {
        "checkpoints": len(rows),
        "seconds_per_checkpoint": round((time.perf_counter() - t0) / max(len(rows), 1), 3),
        "xcouple_max_median": round(statistics.median(xmax), 4),
        "xcouple_max_range": [round(min(xmax), 4), round(max(xmax), 4)],
        "spearman": {
            "xcouple_max_vs_overshoot_violations": round(spearman(xmax, ovs), 3),
            "xcouple_max_vs_offset_violations": round(spearman(xmax, off), 3),
            "xcouple_mean_vs_overshoot_violations": round(spearman(xmean, ovs), 3),
            "xcouple_mean_vs_offset_violations": round(spearman(xmean, off), 3),
        },
        # both fall as training goes on: the same, with training progress held fixed
        "spearman_second_half_of_training": {
            "checkpoints": len(late),
            "xcouple_max_vs_overshoot_violations": round(
                spearman([xmax[i] for i in late], [ovs[i] for i in late]), 3
            ),
            "xcouple_max_vs_offset_violations": round(
                spearman([xmax[i] for i in late], [off[i] for i in late]), 3
            ),
        },
        "spearman_within_a_checkpoint_step_median": {
            "xcouple_max_vs_overshoot_violations": within_step(ovs),
            "xcouple_max_vs_offset_violations": within_step(off),
        },
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    parser.add_argument("--network", type=Path, default=None, help="a paper-level checkpoint zip")
    parser.add_argument("--budget", type=int, default=2000)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--sweep", type=Path, default=None, help="a sweep's out dir: the coupling study")
    parser.add_argument("--out", type=Path, default=None, help="keep the trained network here")
    parser.add_argument("--coupling-only", action="store_true", help="only the --sweep coupling study")
    args = parser.parse_args()
    from quadsweep.pipeline.evaluate import controller_for
    from quadsweep.pipeline.trial_state import spec_of_checkpoint

    result: dict = {"budget": args.budget, "seeds": args.seeds}
    with tempfile.TemporaryDirectory(prefix="qs-falsify-", dir="/tmp") as tmp:
        if args.coupling_only:
            result["coupling"] = coupling_study(args.sweep.resolve())
            print(json.dumps(result))
            return
        network = args.network or paper_level_network((args.out or Path(tmp) / "train").resolve())
        trained = spec_of_checkpoint(network)
        result["network"] = str(network)
        controllers = {
            "pid2": make_controller("pid2"),
            "network": controller_for(str(network), trained.obs if trained else "err3"),
        }
        for name, ctl in controllers.items():
            for condition in CONDITIONS:
                result[f"{name}/{condition}"] = compare(ctl, condition, args.budget, args.seeds, Path(tmp))
                if not args.json:
                    print(name, condition, json.dumps(result[f"{name}/{condition}"]), flush=True)
        if args.sweep:
            result["coupling"] = coupling_study(args.sweep.resolve())
            if not args.json:
                print("coupling", json.dumps(result["coupling"]), flush=True)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
