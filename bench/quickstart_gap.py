"""The small-budget training gap: the old quickstart trial (SB3 TD3 32x32, err3, multi-axis
queries, Gaussian noise 0.1, 30,000 steps, nominal) trained with the code of a given source
tree, on several seeds, and its final checkpoint judged on the validation queries (eval seed
0) and on fresh test queries (``--test-seed``).

``--tree DIR`` runs another checkout's code (``git worktree add DIR COMMIT``; a tree with
the ``quadsweep`` namespace): its packages
go first on ``sys.path``, and only APIs that both trees share are used (``TrialSpec``,
``run_trial``, ``trial_paths``, the per-checkpoint Parquet files, ``controller_for``,
``evaluate_controller``). Each seed is
trained once, in order, one core. ``--rejudge RUN.json OUT`` judges a kept run's
final checkpoints again with this tree's evaluator (the trees draw their evaluation episodes
differently). Two runs are compared with ``--compare A.json B.json``: a Mann-Whitney rank
test per OK column and on their sum, and the IQM with 95% stratified-bootstrap CIs (rliable).

Usage: ``python -m bench.quickstart_gap [--tree DIR] [--seeds 8] [--out DIR] [--json]``, or
``--rejudge RUN.json OUT``, or ``--compare OLD.json NEW.json``; the last line is one JSON
object.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

COLUMNS = ("ok_rise", "ok_offset", "ok_overshoot")


def trial_fields(seed: int) -> dict:
    """The quickstart trial as ``grids/quickstart.yaml`` had it up to this change."""
    return {
        "algo": "td3",
        "layers": [32, 32],
        "obs": "err3",
        "train_condition": "nominal",
        "total_steps": 30000,
        "checkpoints": 3,
        "seed": seed,
        "query_mode": "multi_axis",
        "action_noise": {"kind": "normal", "sigma": 0.1},
        "eval": {"queries": 100, "query_class": "easy", "test_conditions": ["nominal"], "eval_seed": 0},
    }


def run(tree: Path | None, seeds: int, out: Path, test_seed: int) -> dict:
    if tree is not None:
        sys.path.insert(0, str(tree.resolve()))
    import dataclasses

    import pyarrow.parquet as pq

    import quadsweep
    from quadsweep.pipeline.evaluate import controller_for, evaluate_controller
    from quadsweep.pipeline.spec import TrialSpec
    from quadsweep.pipeline.trial import run_trial
    from quadsweep.pipeline.trial_state import trial_paths

    source = str(Path(quadsweep.__file__).resolve().parents[1])
    rows = []
    for seed in range(seeds):
        spec = TrialSpec.from_dict(trial_fields(seed))
        t0 = time.perf_counter()
        run_trial(spec, out)
        step = spec.total_steps
        path = out / "results" / spec.trial_id / f"evaluations_{step}.parquet"
        if path.exists():  # a tree from before trials were compacted when they end
            val = pq.read_table(path).to_pylist()[0]
        else:
            from quadsweep.store.results import read_evaluations

            val = next(r for r in read_evaluations(out, spec.trial_id) if r["checkpoint_step"] == step)
        test_spec = dataclasses.replace(spec.eval, eval_seed=test_seed)
        controller = controller_for(str(trial_paths(out, spec)[1] / f"step_{step}.zip"), spec.obs)
        test = evaluate_controller(controller, test_spec, "nominal", spec.model)
        rows.append(
            {
                "seed": seed,
                "validation": {c: val[c] for c in COLUMNS},
                "test": {c: test.metrics[c] for c in COLUMNS},
                "wall_s": time.perf_counter() - t0,
            }
        )
        print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    return {"source": source, "seeds": seeds, "test_seed": test_seed, "runs": rows}


def rejudge(run: dict, out: Path, test_seed: int) -> dict:
    """A kept run's final checkpoints judged again by this tree's evaluator on test queries
    (``test_seed``): the two trees draw their evaluation episodes differently, so only a
    common judge compares their training."""
    import dataclasses

    from quadsweep.pipeline.evaluate import controller_for, evaluate_controller
    from quadsweep.pipeline.spec import TrialSpec

    rows = []
    for entry in run["runs"]:
        spec = TrialSpec.from_dict(trial_fields(entry["seed"]))
        zips = sorted((out / "trials").glob(f"*/checkpoints/step_{spec.total_steps}.zip"))
        # the old tree's trial ids differ from this tree's: find the seed's by its spec file
        path = next(
            z for z in zips if json.loads((z.parents[1] / "spec.json").read_text())["seed"] == entry["seed"]
        )
        ev = dataclasses.replace(spec.eval, eval_seed=test_seed)
        metrics = evaluate_controller(controller_for(str(path), spec.obs), ev, "nominal", spec.model).metrics
        rows.append({**entry, "test": {c: metrics[c] for c in COLUMNS}})
    return {**run, "test_seed": test_seed, "judge": "this tree", "runs": rows}


def compare(old: dict, new: dict, queries: str) -> dict:
    """Rank test and IQM with bootstrap CIs of each OK column (and their sum), old against new."""
    import numpy as np
    from rliable import library as rly
    from rliable import metrics
    from scipy.stats import mannwhitneyu

    def matrix(run: dict, col: str) -> np.ndarray:
        if col == "ok_sum":
            return np.array([[sum(r[queries][c] for c in COLUMNS)] for r in run["runs"]])
        return np.array([[r[queries][col]] for r in run["runs"]])

    out = {}
    for col in (*COLUMNS, "ok_sum"):
        a, b = matrix(old, col), matrix(new, col)
        iqm = lambda x: np.array([metrics.aggregate_iqm(x)])  # noqa: E731
        points, cis = rly.get_interval_estimates(
            {"old": a, "new": b}, iqm, reps=2000, confidence_interval_size=0.95
        )
        test = mannwhitneyu(a[:, 0], b[:, 0], alternative="two-sided")
        out[col] = {
            "old_median": float(np.median(a)),
            "new_median": float(np.median(b)),
            "old_iqm": float(points["old"][0]),
            "old_iqm_ci": [float(cis["old"][0, 0]), float(cis["old"][1, 0])],
            "new_iqm": float(points["new"][0]),
            "new_iqm_ci": [float(cis["new"][0, 0]), float(cis["new"][1, 0])],
            "mannwhitney_p": float(test.pvalue),
        }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--tree", type=Path, default=None, help="a checkout whose code trains")
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--test-seed", type=int, default=1000)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--compare", nargs=2, type=Path, default=None, metavar=("OLD", "NEW"))
    parser.add_argument("--rejudge", nargs=2, type=Path, default=None, metavar=("RUN.json", "OUT"))
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if args.rejudge:
        run_json, out = args.rejudge
        result = rejudge(json.loads(run_json.read_text().strip().splitlines()[-1]), out, args.test_seed)
    elif args.compare:
        old, new = (json.loads(p.read_text().strip().splitlines()[-1]) for p in args.compare)
        import numpy as np

        np.random.seed(0)  # rliable's bootstrap draws from numpy's global generator
        result = {q: compare(old, new, q) for q in ("validation", "test")}
    else:
        import tempfile

        with tempfile.TemporaryDirectory(prefix="qs-gap-", dir="/tmp") as tmp:
            out = (args.out or Path(tmp)).resolve()
            result = run(args.tree, args.seeds, out, args.test_seed)
    if not args.json:
        print(json.dumps(result, indent=1))
    print(json.dumps(result))


if __name__ == "__main__":
    main()
