"""Benchmark of robust training: the recipes of ``grids/robust.yaml`` (trained nominal, under
motor failure, under wind, under a mixture; each its own observation set) on several seeds,
each judged under every test condition on fresh test queries, beside PID2 on the same ones.

Selection never sees the reported numbers: each seed's checkpoint is the one with the
highest validation STL score (eval seed 0) averaged over the conditions the recipe was
trained under (a mixture: every member with a positive weight), then measured on test
queries (``--test-seed``, default 1000) under each test condition of the grid. Printed per
recipe and test condition: the median, minimum and maximum over seeds of the three OK
columns and of their sum (``ok_sum``), PID2's row, and the ceiling: per (episode, axis), the
best that any controller judged here (every recipe's selected checkpoints, both PIDs) did
on the same queries and disturbances, aggregated as the paper's columns, and per recipe the
same over its own seeds alone (``seeds_ceiling_ok_sum``). Every column also
comes per axis (roll, pitch, yaw), with the share of samples where the altitude loop's thrust
and motor 1 were at their caps. The last line is one JSON object.

Usage: ``python -m bench.robust [--json] [--grid grids/robust.yaml] [--seeds N] [--out DIR]
[--workers W] [--test-seed 1000] [--query-class easy] [--curves N] [--fly ALLOCATION]``. ``--out`` keeps (and
resumes) the sweep; ``--query-class medium`` judges the same checkpoints on harder test
queries; ``--curves N`` also tests every selected checkpoint at N severities from 0 to 1.5x
the default of each condition (the severity curves); ``--fly desaturate`` tests the same
checkpoints and PIDs with another allocation than they were trained with (a what-if,
flagged in the output); ``--fly desaturate-in-range`` shifts their commands as ``desaturate`` does
and clips them to the action's range (``CMD_LIMITS``): what the one correction a network could
command itself buys, on the plain mixer. ``--training-episodes N`` (default 200; 0: none) flies each selected
checkpoint through N episodes of its own training env and sets the shares of steps at the
physics' limits there (the thrust at its cap, motor 1 capped, wind beyond authority) beside
the same shares of its evaluation episodes under each condition it was trained under, at the
severity it was trained at (``training_vs_evaluation``, medians over seeds): whether training
visited the states evaluation judges.
Each recipe also carries its training curve: per checkpoint, the median over seeds of the
validation OK sum over its training conditions (``validation_ok_sum``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import tempfile
from pathlib import Path

import numpy as np
import yaml

from bench.quality import OK, spread
from quadsweep.dashboards.recipes import recipe_label
from quadsweep.env.allocation import desaturate
from quadsweep.env.conditions import Condition, SeverityRange
from quadsweep.env.params import CMD_LIMITS, get_preset
from quadsweep.env.pid import make_controller
from quadsweep.pipeline.evaluate import controller_for, evaluate_controller
from quadsweep.pipeline.spec import TrialSpec
from quadsweep.pipeline.train import make_env
from quadsweep.pipeline.trial import checkpoint_controller, flying
from quadsweep.pipeline.windows import fly_training_env, training_shares
from quadsweep.stl.observers import (
    OFFSET_VIOLATIONS,
    OVERSHOOT_VIOLATIONS,
    RISING_NOT_REACHED,
    RISING_REACHED,
    table_columns,
)
from quadsweep.store import schema as S
from quadsweep.store.database import read_rows
from quadsweep.store.outdir import OutDir
from quadsweep.sweep.grid import parse_grid
from quadsweep.sweep.orchestrate import run_sweep

ROOT = Path(__file__).resolve().parents[1]
IN_RANGE = "desaturate-in-range"  # --fly: the desaturating shift within the action's range


class InRange:
    """A controller on the plain mixer whose commands are shifted as ``desaturate`` shifts
    them, then clipped to the action's range: a correction within what a policy can command."""

    def __init__(self, controller, pwm_max: float):
        self.controller, self.pwm_max = controller, pwm_max
        self.limits = np.asarray(CMD_LIMITS)

    def reset(self, n: int) -> None:
        self.controller.reset(n)

    def __call__(self, inp) -> np.ndarray:
        cmd = np.array(self.controller(inp), dtype=np.float64)
        desaturate(cmd, np.ascontiguousarray(inp.failure_factor, dtype=np.float64), self.pwm_max)
        cmd[:, 1:] = np.clip(cmd[:, 1:], -self.limits, self.limits)
        return cmd


def flown_as(args, spec: TrialSpec, controller):
    """``controller`` (on ``spec``'s vehicle) as ``--fly`` asks: unchanged, or in range."""
    if args.fly == IN_RANGE:
        return InRange(controller, _preset(spec).params.pwm_max)
    return controller


SHARES = (S.THRUST_SATURATED, S.MOTOR1_CAPPED, S.BEYOND_AUTHORITY)
SHORT = {S.OK_RISE: "rise", S.OK_OFFSET: "offset", S.OK_OVERSHOOT: "overshoot", "ok_sum": "ok_sum"}


def selection_conditions(spec: TrialSpec) -> set[str]:
    """The test conditions a recipe is selected on: the ones it was trained under."""
    return {m.name for m in spec.training.members if m.weight > 0}


def select(rows: list[dict], conditions: set[str]) -> tuple[int, float]:
    """(checkpoint, score): the highest validation STL score averaged over ``conditions``."""
    by_step: dict[int, dict[str, float]] = {}
    for r in rows:
        if r["test_condition"] in conditions:
            by_step.setdefault(r["checkpoint_step"], {})[r["test_condition"]] = r[S.STL_SCORE]
    scored = [(statistics.mean(v.values()), step) for step, v in by_step.items() if set(v) == conditions]
    score, step = max(scored, key=lambda x: (x[0] if x[0] == x[0] else -1.0, x[1]))
    return step, score


def validation_curve(rows: list[dict], conditions: set[str]) -> dict[int, float]:
    """Per checkpoint step, the validation OK sum averaged over ``conditions``: how the
    training went, on the queries selection sees."""
    by_step: dict[int, list[float]] = {}
    for r in rows:
        if r["test_condition"] in conditions:
            by_step.setdefault(r["checkpoint_step"], []).append(r["ok_sum"])
    return {step: statistics.mean(v) for step, v in by_step.items() if len(v) == len(conditions)}


def judged(metrics: dict) -> dict:
    return {
        **{c: metrics[c] for c in OK},
        "ok_sum": sum(metrics[c] for c in OK),
        **{c: metrics[c] for c in S.PER_AXIS_METRICS},
    }


def seed_spreads(runs: list[dict]) -> dict:
    """Per column of one row per seed: its spread over seeds (median, min, max, IQM and CI),
    rounded to 0.01, under the short names the tables print."""
    return {
        SHORT.get(k, k): {
            s: [round(x, 2) for x in v] if isinstance(v, list) else round(v, 2)
            for s, v in spread([r[k] for r in runs]).items()
        }
        for k in runs[0]
    }


def ceiling(episodes: list[dict]) -> dict:
    """The best any of these controllers did on each (episode, axis) of the same queries and
    disturbances, aggregated as the paper's columns: an upper bound of what was reached, which
    tells the physics' limit (every controller stops there) from a training gap (one does
    better). Plateaus depend only on the query, so the rows line up."""
    rows = {k: np.asarray(v) for k, v in episodes[0].items()}
    for ep in episodes[1:]:
        for k in (OFFSET_VIOLATIONS, OVERSHOOT_VIOLATIONS, RISING_NOT_REACHED):
            rows[k] = np.minimum(rows[k], ep[k])
        rows[RISING_REACHED] = np.maximum(rows[RISING_REACHED], ep[RISING_REACHED])
    out = table_columns(rows)
    axis = rows["axis"]
    for name in S.AXIS_NAMES:
        cols = table_columns({k: v[axis == name] for k, v in rows.items()})
        out.update({f"{ok}_{name}": cols[ok] for ok in OK})
    return {**{c: out[c] for c in OK}, "ok_sum": sum(out[c] for c in OK), **{c: out[c] for c in S.AXIS_OK}}


def training_vs_evaluation(
    out: Path, spec: TrialSpec, step: int, episodes: int, test_eval, evaluated: dict[str, dict]
) -> dict[str, dict[str, dict[str, float]]]:
    """Per condition the checkpoint was trained under: its shares of steps at the physics'
    limits over ``episodes`` episodes of its training env (seeded by the test seed), and over
    its evaluation episodes under that condition at the trained severity (test queries; from
    ``evaluated``, the metrics by condition label, where the test conditions hold it)."""
    policy = controller_for(
        str(OutDir(out).checkpoint(spec.trial_id, step)), spec.obs, spec.train_condition, spec.model
    )
    env = make_env(spec).unwrapped  # the env allocates; the policy flies it unallocated
    samples = fly_training_env(env, policy, episodes, test_eval.eval_seed)
    out_shares = {}
    for member in spec.training.members:
        if member.weight <= 0 or isinstance(member.severity, SeverityRange):
            continue  # a severity range has no one evaluation to set beside it
        cond = Condition(member.name, member.severity)
        label = cond.label(_preset(spec))
        if label not in evaluated:
            controller = checkpoint_controller(out, spec, step)
            evaluated[label] = evaluate_controller(controller, test_eval, cond, spec.model).metrics
        trained = training_shares(samples, spec.model, member.name)
        out_shares[label] = {k: {"training": trained[k], "evaluation": evaluated[label][k]} for k in SHARES}
    return out_shares


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    parser.add_argument("--grid", type=Path, default=ROOT / "grids" / "robust.yaml")
    parser.add_argument("--seeds", type=int, default=None, help="seeds 0..N-1 (default: the grid's)")
    parser.add_argument("--test-seed", type=int, default=1000)
    parser.add_argument(
        "--query-class", default=None, help="test queries of this class (default: the grid's)"
    )
    parser.add_argument("--out", type=Path, default=None, help="keep the sweep here (resumable)")
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument(
        "--curves", type=int, default=0, help="also test at N severities from 0 to 1.5x the default"
    )
    parser.add_argument(
        "--fly", default=None, help="test every checkpoint and PID with this allocation instead (what-if)"
    )
    parser.add_argument(
        "--training-episodes",
        type=int,
        default=200,
        help="fly each selected checkpoint through N episodes of its training env (0: none)",
    )
    args = parser.parse_args()
    other_vehicle = args.fly not in (None, IN_RANGE)  # --fly names an allocation
    data = yaml.safe_load(args.grid.read_text())
    if args.seeds:
        blocks = data["axes"] if isinstance(data["axes"], list) else [data["axes"]]
        for block in blocks:
            block["seed"] = list(range(args.seeds))
    if args.workers:
        data.setdefault("resources", {})["workers"] = args.workers
    grid = parse_grid(data)
    conditions = list(grid.trials[0].eval.test_conditions)
    if args.curves:
        preset = get_preset(grid.trials[0].model)
        for name in ("motor_failure", "wind"):
            top = 1.5 * Condition(name).resolved(preset)
            for sev in np.linspace(0.0, top, args.curves):
                cond = Condition(name, round(float(sev), 4))
                if cond.resolved(preset) != Condition(name).resolved(preset) and cond not in conditions:
                    conditions.append(cond)
    with tempfile.TemporaryDirectory(prefix="qs-robust-", dir="/tmp") as tmp:
        out = (args.out or Path(tmp) / "sweep").resolve()
        run_sweep(grid, out, echo=lambda _: None)
        rows = read_rows(
            out,
            "SELECT e.trial_id, e.checkpoint_step, e.test_condition, e.stl_score, "
            "e.ok_rise + e.ok_offset + e.ok_overshoot AS ok_sum, t.spec_json, "
            "t.train_cpu_s FROM evaluations e JOIN trials t USING (trial_id)",
        )
        ours = {t.trial_id: t for t in grid.trials}
        recipes: dict[str, dict] = {}
        episodes: dict[str, list[dict]] = {}  # by test condition: every judged controller's rows
        for trial_id, spec in ours.items():
            mine = [r for r in rows if r["trial_id"] == trial_id]
            if not mine:
                continue
            step, score = select(mine, selection_conditions(spec))
            label = recipe_label(
                {"algo": spec.algo, "layers": spec.layers_text(), "obs": spec.obs, **_recipe_fields(spec)}
            )
            entry = recipes.setdefault(
                label,
                {"seeds": [], "by_condition": {}, "episodes": {}, "cpu_s": [], "shares": [], "curves": []},
            )
            entry["curves"].append(validation_curve(mine, selection_conditions(spec)))
            entry["seeds"].append({"seed": spec.seed, "step": step, "validation_score": score})
            entry["cpu_s"].append(mine[0]["train_cpu_s"])
            entry["total_steps"] = spec.total_steps
            flown = (
                dataclasses.replace(spec, allocation=args.fly, identity=trial_id) if other_vehicle else spec
            )
            controller = flown_as(args, spec, checkpoint_controller(out, flown, step))
            ev = dataclasses.replace(
                spec.eval, eval_seed=args.test_seed, query_class=args.query_class or spec.eval.query_class
            )
            evaluated = {}
            for cond in conditions:
                evaluation = evaluate_controller(controller, ev, cond, spec.model)
                label_c = cond.label(_preset(spec))
                evaluated[label_c] = evaluation.metrics
                entry["by_condition"].setdefault(label_c, []).append(judged(evaluation.metrics))
                episodes.setdefault(label_c, []).append(evaluation.episodes)
                entry["episodes"].setdefault(label_c, []).append(evaluation.episodes)
            if args.training_episodes and not args.fly:
                shares = training_vs_evaluation(out, spec, step, args.training_episodes, ev, evaluated)
                entry["shares"].append(shares)
        spec0 = grid.trials[0]
        test_eval = dataclasses.replace(
            spec0.eval, eval_seed=args.test_seed, query_class=args.query_class or spec0.eval.query_class
        )
        pid2 = {}
        for cond in conditions:
            label_c = cond.label(_preset(spec0))
            for name in ("pid2", "pid1"):
                vehicle = dataclasses.replace(
                    spec0, allocation=args.fly if other_vehicle else spec0.allocation
                )
                pid = flown_as(args, spec0, flying(vehicle, make_controller(name)))
                evaluation = evaluate_controller(pid, test_eval, cond, spec0.model)
                episodes.setdefault(label_c, []).append(evaluation.episodes)
                if name == "pid2":
                    pid2[label_c] = judged(evaluation.metrics)
    result: dict = {
        "grid": data["name"],
        "test_seed": args.test_seed,
        "query_class": test_eval.query_class,
        "selection": "highest validation STL score averaged over the recipe's training conditions",
        "allocation": args.fly or spec0.allocation,
        "total_steps": data.get("total_steps"),  # the grid's budget; a recipe's own is beside it
        "flown_instead_of_trained": bool(args.fly and args.fly != spec0.allocation),
        "pid2": {c: {SHORT.get(k, k): round(v, 2) for k, v in m.items()} for c, m in pid2.items()},
        "ceiling": {
            c: {SHORT.get(k, k): round(v, 2) for k, v in ceiling(e).items()} for c, e in episodes.items()
        },
        "recipes": {},
    }
    for label, entry in recipes.items():
        summary = {
            "seeds": entry["seeds"],
            "train_cpu_s_median": statistics.median(entry["cpu_s"]),
            "total_steps": entry["total_steps"],
            # per checkpoint step: the median over seeds of the validation OK sum
            "validation_ok_sum": {
                step: round(statistics.median(c[step] for c in entry["curves"] if step in c), 1)
                for step in sorted(set().union(*entry["curves"]))
            },
        }
        if entry["shares"]:
            first = entry["shares"][0]
            summary["training_vs_evaluation"] = {
                cond: {
                    SHORT.get(k, k): {
                        side: round(statistics.median(s[cond][k][side] for s in entry["shares"]), 2)
                        for side in ("training", "evaluation")
                    }
                    for k in first[cond]
                }
                for cond in first
            }
        # The same envelope as the ceiling's over this recipe's own seeds: how far above its
        # median a per-episode best of equally trained networks lies, which the ceiling of
        # every controller here includes.
        summary["seeds_ceiling_ok_sum"] = {
            cond: round(ceiling(eps)["ok_sum"], 2) for cond, eps in entry["episodes"].items()
        }
        for cond, runs in entry["by_condition"].items():
            summary[cond] = seed_spreads(runs)
        result["recipes"][label] = summary
    if not args.json:
        _print_table(result)
    print(json.dumps(result))


def _preset(spec: TrialSpec):
    return get_preset(spec.model)


def _recipe_fields(spec: TrialSpec) -> dict:
    """What quadsweep.dashboards.recipes.recipe_label reads besides the network: the training and the
    spec (its hash tells recipes apart)."""
    return {"train_condition": spec.train_condition, "spec_json": spec.canonical()}


def _print_table(result: dict) -> None:
    print(
        f"{result['grid']}: test queries ({result['query_class']}, seed {result['test_seed']}); "
        "median [min, max] over seeds"
    )
    rows = [
        (name, {c: {k: {"median": v} for k, v in m.items()} for c, m in result[key].items()})
        for name, key in (("PID2", "pid2"), ("ceiling (best of every controller here)", "ceiling"))
    ]
    rows += [
        (label, {c: v for c, v in s.items() if isinstance(v, dict) and c != "training_vs_evaluation"})
        for label, s in result["recipes"].items()
    ]
    for label, by_cond in rows:
        print(label)
        for cond, cols in by_cond.items():
            cells = "  ".join(
                f"{k} {v['median']:.2f}" + (f" [{v['min']:.2f}, {v['max']:.2f}]" if "min" in v else "")
                for k, v in cols.items()
                if k in SHORT.values()
            )
            print(f"  {cond:>14}: {cells}")
    print("% of steps at the physics' limits, training episodes / evaluation (median over seeds)")
    for label, s in result["recipes"].items():
        for cond, shares in s.get("training_vs_evaluation", {}).items():
            cells = "  ".join(f"{k} {v['training']:.1f} / {v['evaluation']:.1f}" for k, v in shares.items())
            print(f"  {label} under {cond}: {cells}")


if __name__ == "__main__":
    main()
