"""The front door, measured: ``make run``'s sweep of ``grids/quickstart.yaml`` through the real
CLI (``sweep run``, then ``sweep report``), timed end to end, and the report's best network
(admitted by the rule or not, as the report says) on the validation queries and re-evaluated
on fresh test queries (``sweep report --test-seed``), with PID2 on the same queries. Each
seed's selected checkpoint is printed too, and whether the rule admits it.

Usage: ``python -m bench.quickstart [--json] [--grid grids/quickstart.yaml] [--out DIR]
[--test-seed 1000]``; the last line is one JSON object. Without ``--out`` a temporary
directory is used (a kept one is resumed: its wall time is then not the front door's).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from quadsweep.dashboards.tables import RULE, build_report
from quadsweep.store import schema as S

ROOT = Path(__file__).resolve().parents[1]
SWEEP = Path(sys.executable).parent / "sweep"
COLUMNS = (S.OK_RISE, S.OK_OFFSET, S.OK_OVERSHOOT, S.CHATTER)
TARGET = {S.OK_RISE: 97.0, S.OK_OFFSET: 97.0, S.OK_OVERSHOOT: 96.0}  # issue 25, validation queries


def columns(row: dict) -> dict:
    return {c: round(row[c], 3) for c in COLUMNS}


def best_rows(report) -> tuple[dict, dict]:
    """(the best network's row, PID2's row) of the nominal table."""
    rows = report.tables["pids_and_best_networks"]
    network = next(r for r in rows if r["controller"] not in ("pid1", "pid2"))
    pid2 = next(r for r in rows if r["controller"] == "pid2")
    return network, pid2


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    parser.add_argument("--grid", type=Path, default=ROOT / "grids" / "quickstart.yaml")
    parser.add_argument("--out", type=Path, default=None, help="keep the sweep here")
    parser.add_argument("--test-seed", type=int, default=1000)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="qs-quickstart-", dir="/tmp") as tmp:
        out = (args.out or Path(tmp) / "quickstart").resolve()
        t0 = time.perf_counter()
        subprocess.run([str(SWEEP), "run", str(args.grid), "--out", str(out)], check=True)
        sweep_s = time.perf_counter() - t0
        subprocess.run([str(SWEEP), "report", str(out)], check=True, stdout=subprocess.DEVNULL)
        wall_s = time.perf_counter() - t0
        validation = build_report(out)
        test = build_report(out, test_seed=args.test_seed)
    net_val, pid2_val = best_rows(validation)
    net_test, pid2_test = best_rows(test)
    pid2_by = {"nominal": pid2_val}
    per_seed = [
        {
            "trial_id": r["trial_id"],
            "checkpoint_step": r["checkpoint_step"],
            "admitted": RULE.admits(r, pid2_by[r["condition"]]),
            **columns(r),
        }
        for r in validation.tables.get("selected_per_seed", [])
        if r["condition"] == "nominal"
    ]
    result = {
        "grid": str(args.grid.relative_to(ROOT) if args.grid.is_relative_to(ROOT) else args.grid),
        "wall_s": round(wall_s, 1),  # sweep run + sweep report, what `make run` does after the install
        "sweep_run_s": round(sweep_s, 1),
        "best": {
            "trial_id": net_val["trial_id"],
            "checkpoint_step": net_val["checkpoint_step"],
            "admitted": RULE.admits(net_val, pid2_val),
        },
        "validation": {"network": columns(net_val), "pid2": columns(pid2_val)},
        "test": {"network": columns(net_test), "pid2": columns(pid2_test), "test_seed": args.test_seed},
        "per_seed": per_seed,
        "robustness_table": "robustness" in validation.tables,
        "meets_target": all(net_val[c] >= t for c, t in TARGET.items()) and RULE.admits(net_val, pid2_val),
        "test_within_1_5": all(abs(net_test[c] - net_val[c]) <= 1.5 for c in TARGET),
    }
    if not args.json:
        print(json.dumps(result, indent=1))
    print(json.dumps(result))


if __name__ == "__main__":
    main()
