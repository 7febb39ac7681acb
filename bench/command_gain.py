"""Benchmark of slower networks: every recipe of a grid (``bench/robust.py``'s recipes, its
selected checkpoints) flown with its attitude commands scaled by a gain k <= 1, the thrust
untouched. The network k * pi is one network still (its output layer scaled), slower than pi
by the factor k wherever pi is not at its bounds: what the overshoot clause of the medium
queries rewards (docs/recipes.md, "Harder queries").

The gain is chosen on validation queries only (eval seed 0, ``--select-class``, default
medium, nominal): per recipe, the gain of ``--gains`` with the highest median OK overshoot
over seeds among those that keep the lead on OK rise and OK offset over PID2 on the same
queries (the larger on a tie), and whether it reaches PID2's OK overshoot there (the issue's
medium-query goal, on validation). Then the chosen gain and the gain 1 are
measured on fresh test queries (``--test-seed``, default 1000) of every ``--classes`` (default
easy and medium) under every test condition of the grid, beside PID2 on the same queries:
the median, minimum and maximum over seeds of the three OK columns and their sum, with
rliable's IQM and 95% CI.

Usage: ``python -m bench.command_gain --out DIR [--json] [--grid docs/experiments/robust-vehicle/grid.yaml]
[--gains 1,0.8,0.7,0.6,0.5] [--select-class medium] [--classes easy,medium] [--test-seed
1000]``. ``--out`` is a trained sweep of the grid (``bench/robust.py --out DIR`` trains it);
trials without evaluations are left out. The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np
import yaml

from bench.robust import OK, SHORT, _recipe_fields, judged, seed_spreads, select, selection_conditions
from quadsweep.dashboards.recipes import recipe_label
from quadsweep.env.conditions import Condition
from quadsweep.env.params import get_preset
from quadsweep.env.pid import make_controller
from quadsweep.pipeline.evaluate import evaluate_controller
from quadsweep.pipeline.spec import EvalSpec, TrialSpec
from quadsweep.pipeline.trial import checkpoint_controller, flying
from quadsweep.store.database import read_rows
from quadsweep.sweep.grid import parse_grid

ROOT = Path(__file__).resolve().parents[1]


class CommandGain:
    """A controller whose roll, pitch and yaw commands are scaled by ``gain``."""

    def __init__(self, controller, gain: float):
        self.controller, self.gain = controller, gain

    def reset(self, n: int) -> None:
        self.controller.reset(n)

    def __call__(self, inp) -> np.ndarray:
        cmd = np.array(self.controller(inp), dtype=np.float64)
        cmd[:, 1:] *= self.gain
        return cmd


def columns(metrics: dict) -> dict[str, float]:
    return {k: v for k, v in judged(metrics).items() if k in (*OK, "ok_sum")}


def medians(runs: list[dict[str, float]]) -> dict[str, float]:
    return {k: float(np.median([r[k] for r in runs])) for k in runs[0]}


def keeps_the_lead(ours: dict[str, float], pid2: dict[str, float]) -> bool:
    """What the medium-query goal keeps: OK rise and OK offset above PID2's."""
    return ours["ok_rise"] > pid2["ok_rise"] and ours["ok_offset"] > pid2["ok_offset"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    parser.add_argument("--grid", type=Path, default=ROOT / "grids" / "robust-vehicle.yaml")
    parser.add_argument("--out", type=Path, required=True, help="the grid's trained sweep")
    parser.add_argument("--gains", default="1,0.8,0.7,0.6,0.5", help="the gains to choose from")
    parser.add_argument("--select-class", default="medium", help="the validation queries' class")
    parser.add_argument("--classes", default="easy,medium", help="the test queries' classes")
    parser.add_argument("--test-seed", type=int, default=1000)
    args = parser.parse_args()
    gains = sorted({float(g) for g in args.gains.split(",")}, reverse=True)
    if not gains or not all(0 < g <= 1 for g in gains):
        parser.error(f"--gains: expected gains in (0, 1], got {args.gains!r}")
    if not (args.out / "trials").is_dir():
        parser.error(f"--out: expected a sweep's out dir (with trials/), got {str(args.out)!r}")
    data = yaml.safe_load(args.grid.read_text())
    grid = parse_grid(data)
    spec0 = grid.trials[0]
    conditions = list(spec0.eval.test_conditions)
    nominal = Condition("nominal")
    preset = get_preset(spec0.model)
    rows = read_rows(
        args.out.resolve(),
        "SELECT trial_id, checkpoint_step, test_condition, stl_score FROM evaluations",
    )

    def queries(seed: int, query_class: str) -> EvalSpec:
        return dataclasses.replace(spec0.eval, eval_seed=seed, query_class=query_class)

    def pid2(ev: EvalSpec, cond: Condition) -> dict[str, float]:
        controller = flying(spec0, make_controller("pid2"))
        return columns(evaluate_controller(controller, ev, cond, spec0.model).metrics)

    recipes: dict[str, list[tuple[TrialSpec, int]]] = {}
    for spec in grid.trials:
        mine = [r for r in rows if r["trial_id"] == spec.trial_id]
        if not mine:
            continue
        step, _ = select(mine, selection_conditions(spec))
        label = recipe_label(
            {"algo": spec.algo, "layers": spec.layers_text(), "obs": spec.obs, **_recipe_fields(spec)}
        )
        recipes.setdefault(label, []).append((spec, step))

    validation = queries(0, args.select_class)
    pid2_validation = pid2(validation, nominal)
    classes = args.classes.split(",")
    pid2_test = {
        qc: {c.label(preset): pid2(queries(args.test_seed, qc), c) for c in conditions} for qc in classes
    }
    result: dict = {
        "grid": data["name"],
        "gains": gains,
        "selection": (
            "the gain with the highest median OK overshoot over seeds on validation queries "
            f"({args.select_class}, eval seed 0, nominal) among those keeping the lead on OK rise and "
            "offset over PID2 (the larger on a tie)"
        ),
        "test_seed": args.test_seed,
        "pid2_validation": {SHORT[k]: round(v, 2) for k, v in pid2_validation.items()},
        "pid2": {
            qc: {c: {SHORT[k]: round(v, 2) for k, v in m.items()} for c, m in by.items()}
            for qc, by in pid2_test.items()
        },
        "recipes": {},
    }
    for label, seeds in recipes.items():
        flown = [(spec, checkpoint_controller(args.out.resolve(), spec, step)) for spec, step in seeds]
        curve = {}
        for gain in gains:
            runs = [
                columns(evaluate_controller(CommandGain(c, gain), validation, nominal, s.model).metrics)
                for s, c in flown
            ]
            curve[gain] = medians(runs)
        leading = [g for g in gains if keeps_the_lead(curve[g], pid2_validation)] or [max(gains)]
        chosen = max(leading, key=lambda g: (curve[g]["ok_overshoot"], g))
        entry: dict = {
            "validation": {str(g): {SHORT[k]: round(v, 2) for k, v in m.items()} for g, m in curve.items()},
            "chosen_gain": chosen,
            "reaches_pid2_on_validation": curve[chosen]["ok_overshoot"] >= pid2_validation["ok_overshoot"]
            and keeps_the_lead(curve[chosen], pid2_validation),
        }
        for gain in sorted({1.0, chosen}, reverse=True):
            tested = {}
            for qc in classes:
                ev = queries(args.test_seed, qc)
                for cond in conditions:
                    runs = [
                        columns(evaluate_controller(CommandGain(c, gain), ev, cond, s.model).metrics)
                        for s, c in flown
                    ]
                    tested.setdefault(qc, {})[cond.label(preset)] = seed_spreads(runs)
            entry[f"gain {gain:g}"] = tested
        result["recipes"][label] = entry
        if not args.json:
            print(label, "chosen gain:", chosen, flush=True)
            for gain, m in curve.items():
                print(
                    f"  validation, gain {gain:g}: " + "  ".join(f"{SHORT[k]} {v:.2f}" for k, v in m.items())
                )
    print(json.dumps(result))


if __name__ == "__main__":
    main()
