"""The study's bill against its price: for each finished bracket of ``grids/paper-fast.yaml``
(``docs/study/*.bracket.json``), what ``sweep run --dry-run --only ...`` prices it at on a fresh
out dir, beside what it measured; and where a gap comes from, by pricing again with each
measured part put in:

- ``rate``: the dry run's cost model (``sweep.estimate.training_costs``) priced at the steps
  each trial of the record really trained, against its measured training CPU-seconds;
- ``share``: the model's share of checkpoints under ASHA against the measured one;
- ``eval``: the dry run's seconds per evaluation against the record's.

The rates are this machine's kept ones (``sweep.machine_rates``), measured where none is kept:
run it with nothing beside it, and ``--remeasure`` where the kept ones were timed beside other
work. Usage: ``python -m bench.study_priced [--json] [--remeasure]``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from bench.tables import ROOT
from quadsweep.pipeline.spec import TrialSpec
from quadsweep.store.merge import readable_out
from quadsweep.store.results import read_metric_table, read_trial_rows
from quadsweep.sweep.estimate import asha_expected_share, estimate, training_costs
from quadsweep.sweep.grid import load_grid
from quadsweep.sweep.grid_part import select_points

STUDY = ROOT / "docs" / "study"
GRID = ROOT / "grids" / "paper-fast.yaml"


def selectors(bracket: str) -> list[str]:
    """A bracket's ``--only`` entries, from its name (``algo-train_condition``)."""
    algo, condition = bracket.split("-", 1)
    return [f"algo={algo}", f"train_condition={condition}"]


def trained(out: Path) -> dict[str, tuple[TrialSpec, int, float, int]]:
    """Each learned trial of ``out``: its spec, the steps it trained, its training CPU-seconds,
    and its evaluations (checkpoints x test conditions)."""
    found = {}
    for trial_id, row in read_trial_rows(out).items():
        spec = TrialSpec.from_stored(json.loads(row["spec_json"]))
        if spec.is_baseline:
            continue
        table = read_metric_table(out, trial_id, "evaluations", ["checkpoint_step"])
        steps = [r["checkpoint_step"] for r in table.to_pylist()] if table is not None else []
        found[trial_id] = (spec, max(steps, default=0), float(row.get("train_cpu_s") or 0.0), len(steps))
    return found


def price(bracket: dict, grid, history: dict, remeasure: bool = False) -> dict:
    name, r = bracket["bracket"], bracket["result"]
    part = select_points(grid, selectors(name))
    with tempfile.TemporaryDirectory() as empty:
        est = estimate(part, Path(empty) / "out", remeasure=remeasure)
    learned = [s for s in part.all_trials if not s.is_baseline]
    mine = {s.trial_id for s in learned}
    trials = {k: v for k, v in history.items() if k in mine}
    _, costs, _ = training_costs(learned)  # the rates the estimate just measured or kept
    model_train = sum(costs[s.algo, s.backend].seconds(s, steps) for s, steps, _, _ in trials.values())
    measured_train = sum(cpu for _, _, cpu, _ in trials.values())
    evaluations = sum(n for *_, n in trials.values())
    share = asha_expected_share(
        len(learned), grid.tune.grace_period, grid.tune.reduction_factor, learned[0].checkpoints
    )
    measured_h = (r["train_cpu_s"] + r["eval_s"]) / 3600
    return {
        "bracket": name,
        "trials": len(trials),
        "priced_cpu_h_expected": round(est.expected_cpu_hours, 3),
        "priced_cpu_h_upper": round(est.cpu_hours, 3),
        "measured_cpu_h": round(measured_h, 3),
        "measured_over_priced": round(measured_h / est.expected_cpu_hours, 3),
        "rate_measured_over_model": round(measured_train / model_train, 3) if model_train else None,
        "share_model": round(share, 3),
        "share_measured": r["asha_share_measured"],
        "eval_s_priced": round(est.eval_s[0], 4),
        "eval_s_measured": round(r["eval_s"] / evaluations, 4) if evaluations else None,
        "rates": {f"{a}/{b}": [round(v, 1), src] for (a, b), (v, src) in est.rates.items()},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    parser.add_argument("--remeasure", action="store_true", help="time every rate again, and keep it")
    args = parser.parse_args()
    grid = load_grid(GRID)
    history = trained(readable_out(STUDY))
    brackets = [json.loads(p.read_text()) for p in sorted(STUDY.glob("*.bracket.json"))]
    rows = [price(b, grid, history, args.remeasure) for b in brackets if b["bracket"] != "pid"]
    priced = sum(r["priced_cpu_h_expected"] for r in rows)
    measured = sum(r["measured_cpu_h"] for r in rows)
    result = {
        "brackets": rows,
        "priced_cpu_h_expected": round(priced, 3),
        "measured_cpu_h": round(measured, 3),
        "measured_over_priced": round(measured / priced, 3),
    }
    if not args.json:
        for r in rows:
            print(
                f"{r['bracket']:>20}: priced {r['priced_cpu_h_expected']:.2f} CPU-h, measured "
                f"{r['measured_cpu_h']:.2f} (x{r['measured_over_priced']:.2f}); rate x"
                f"{r['rate_measured_over_model']}, share {r['share_measured']} vs {r['share_model']}, "
                f"eval {r['eval_s_measured']} vs {r['eval_s_priced']} s"
            )
    print(json.dumps(result))


if __name__ == "__main__":
    main()
