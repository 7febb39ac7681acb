"""The update-to-data trade-off: the paper-level recipe (``grids/paper-level.yaml``, nominal,
err3 64x64, SBX) at fewer gradient steps per environment step and at smaller batches, each
judged as ``bench/quality.py`` judges (each seed's checkpoint selected on the validation
queries, figures on fresh test queries), with what its training cost on the CPU clock.

Settings, one factor at a time around the recipe (8 gradient steps every 8 env steps, SBX's
batch of 256): gradient steps per env step 1, 1/2, 1/4 (``gradient_steps`` 8, 4, 2 of
``train_freq`` 8) at batch 256, and batches 128 and 64 at 1. Every setting trains on the
same seeds in one sweep's out dir (their trial ids differ by their hyperparameters), so
their CPU-seconds are measured side by side on the same machine.

Usage: ``python -m bench.utd [--json] [--algo td3 --algo sac] [--setting "1/4 @ 256" ...]
[--seeds 5] [--out DIR] [--workers 2] [--test-seed 1000]``; the last line is one JSON object:
per algorithm and setting, the median [min, max] and IQM of the three OK columns and chatter on test queries,
and the median and total ``train_cpu_s`` per seed.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
from pathlib import Path

from bench.quality import COLUMNS, OK, ROOT, SHORT, load, on_test_queries, spread
from quadsweep.dashboards.tables import build_report
from quadsweep.env.conditions import Condition
from quadsweep.store.database import open_readonly
from quadsweep.sweep.grid import parse_grid
from quadsweep.sweep.orchestrate import run_sweep

TRAIN_FREQ = 8
# (label, gradient_steps per TRAIN_FREQ env steps, batch size), the cheapest first: a run
# cut short (or resumed from --out) has the settings that cost least
SETTINGS = (
    ("1/4 @ 256", 2, 256),
    ("1/2 @ 256", 4, 256),
    ("1 @ 64", 8, 64),
    ("1 @ 128", 8, 128),
    ("1 @ 256", 8, 256),
)


def setting_grid(algo: str, seeds: int, gradient_steps: int, batch: int, workers: int) -> dict:
    data = load(ROOT / "grids" / "paper-level.yaml", None, [algo], ["err3"], ["nominal"], seeds, False)
    hyper = data["hyperparams"][algo]
    data["hyperparams"][algo] = {
        **hyper,
        "train_freq": TRAIN_FREQ,
        "gradient_steps": gradient_steps,
        "batch_size": batch,
    }
    data["eval"]["test_conditions"] = ["nominal"]
    data["baselines"] = ["pid2"]
    data["resources"] = {"workers": workers, "cpus_per_trial": 1}
    data["name"] = "utd"
    return data


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    parser.add_argument("--algo", action="append", default=None, help="td3, sac (default: both)")
    parser.add_argument(
        "--setting",
        action="append",
        default=None,
        choices=[label for label, _, _ in SETTINGS],
        help="only these settings (default: all)",
    )
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--test-seed", type=int, default=1000)
    parser.add_argument("--out", type=Path, default=None, help="keep (and resume) the sweeps here")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    result: dict = {"seeds": args.seeds, "test_seed": args.test_seed, "train_freq": TRAIN_FREQ, "algos": {}}
    with tempfile.TemporaryDirectory(prefix="qs-utd-", dir="/tmp") as tmp:
        out = (args.out or Path(tmp) / "sweep").resolve()
        for algo in args.algo or ["td3", "sac"]:
            rows = {}
            for label, gradient_steps, batch in SETTINGS:
                if args.setting and label not in args.setting:
                    continue
                grid = parse_grid(setting_grid(algo, args.seeds, gradient_steps, batch, args.workers))
                run_sweep(grid, out, echo=lambda _: None)
                ours = {t.trial_id for t in grid.trials}
                selected = [
                    r for r in build_report(out).tables.get("selected_per_seed", []) if r["trial_id"] in ours
                ]
                con = open_readonly(out)
                try:
                    rel = con.execute("SELECT trial_id, spec_json, train_cpu_s FROM trials")
                    trials = {r[0]: (r[1], r[2]) for r in rel.fetchall()}
                finally:
                    con.close()
                metrics = [
                    on_test_queries(
                        out,
                        {**r, "spec_json": trials[r["trial_id"]][0]},
                        Condition("nominal"),
                        args.test_seed,
                    )
                    for r in selected
                ]
                cpu = [trials[t][1] for t in ours]
                rows[label] = {
                    "gradient_steps": gradient_steps,
                    "batch_size": batch,
                    "seeds": len(metrics),
                    "train_cpu_s_median": round(statistics.median(cpu), 1),
                    "train_cpu_s_total": round(sum(cpu), 1),
                    **{
                        SHORT[c]: {
                            k: v if isinstance(v, list) else round(v, 3)
                            for k, v in spread([m[c] for m in metrics]).items()
                        }
                        for c in COLUMNS
                    },
                    "ok_sum_median": round(statistics.median(sum(m[c] for c in OK) for m in metrics), 2),
                }
                if not args.json:
                    print(algo, label, json.dumps(rows[label]), flush=True)
            result["algos"][algo] = rows
    print(json.dumps(result))


if __name__ == "__main__":
    main()
