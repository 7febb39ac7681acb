"""The tables of the experiment ``robust-vehicle``, rendered from its result file
(``bench/render.py`` fills each page's block of the same ID)."""

from __future__ import annotations

import json

from bench.tables import (
    CONDITION_NAMES,
    ROOT,
    judged,
    md_table,
    ok3,
    recipe_label,
    recipe_name,
    result,
    robust_grid_table,
    source_of,
)


def robust_vehicle_table() -> str:
    """``bench/robust.py --grid docs/experiments/robust-vehicle/grid.yaml``: every recipe under every
    condition."""
    return robust_grid_table("robust-vehicle")


def robust_vehicle_shares_table() -> str:
    """Per recipe and training condition: the shares of steps at the physics' limits in its
    training episodes against its evaluation's, medians over seeds."""
    r = result("robust-vehicle")["result"]
    rows = []
    for label, recipe in r["recipes"].items():
        for cond, shares in recipe.get("training_vs_evaluation", {}).items():
            cells = [f"{v['training']:.1f} / {v['evaluation']:.1f}" for v in shares.values()]
            rows.append([recipe_label(r, label), cond, *cells])
    header = ["recipe", "condition", "thrust at its cap, %", "motor 1 capped, %", "wind beyond authority, %"]
    return md_table(header, rows, "Training episodes / evaluation episodes. " + source_of("robust-vehicle"))


def trained_under_failure_table() -> str:
    """The paper's failure-trained rows beside this grid's failure-trained recipes and the
    nominal-trained ones, tested under motor failure and nominal (OK columns)."""
    published = json.loads((ROOT / "quadsweep" / "dashboards" / "published_tables.json").read_text())
    r = result("robust-vehicle")["result"]
    rows = []
    for table, cond in (("failnonnomnonnom", "motor_failure"), ("failnonnomnom", "nominal")):
        for row in published["tables"][table]:
            rows.append(
                [
                    CONDITION_NAMES[cond],
                    f"the paper's {row['controller'].upper()}, trained under failure",
                    ok3(row),
                ]
            )
        for label, recipe in r["recipes"].items():
            if label.startswith(("td3 64x64 err3+failure ", "td3 64x64 err3+failure+thrust ")) or recipe_name(
                label
            ) in ("err3", "err3 on 20 s flights"):
                rows.append([CONDITION_NAMES[cond], recipe_label(r, label), judged(recipe[cond])])
    header = ["tested under", "controller", "OK rise / offset / overshoot"]
    source = (
        "The paper's rows: `quadsweep/dashboards/published_tables.json` (`original` model, "
        "selected on its test queries). "
    )
    return md_table(header, rows, source + source_of("robust-vehicle"))


def robust_vehicle_curves_table() -> str:
    """Each recipe's training curve: the median validation OK sum every 60k steps."""
    r = result("robust-vehicle")["result"]
    steps = sorted({int(k) for recipe in r["recipes"].values() for k in recipe["validation_ok_sum"]})
    shown = [k for k in steps if k % 60_000 == 0]
    rows = [
        [recipe_label(r, label), *(recipe["validation_ok_sum"].get(str(k), "") for k in shown)]
        for label, recipe in r["recipes"].items()
    ]
    header = ["recipe", *(f"{k // 1000}k steps" for k in shown)]
    note = "Validation queries (eval seed 0), OK sum averaged over the recipe's training conditions. "
    return md_table(header, rows, note + source_of("robust-vehicle"))


def robust_vehicle_envelope_table() -> str:
    """Per recipe and condition: its median OK sum over seeds beside the best of its own seeds
    per episode and axis (the ceiling's envelope, over those seeds alone)."""
    r = result("robust-vehicle")["result"]
    conditions = list(r["pid2"])
    rows = []
    for label, recipe in r["recipes"].items():
        envelope = recipe["seeds_ceiling_ok_sum"]
        cells = [f"{recipe[c]['ok_sum']['median']:.1f} / {envelope[c]:.1f}" for c in conditions]
        rows.append([recipe_label(r, label), *cells])
    ceiling = [f"{r['ceiling'][c]['ok_sum']:.1f}" for c in conditions]
    rows.append(["ceiling (best of every controller here)", *ceiling])
    header = ["recipe", *(CONDITION_NAMES.get(c, c) for c in conditions)]
    note = "OK sum: median of 5 seeds / the best of those 5 per episode and axis. "
    return md_table(header, rows, note + source_of("robust-vehicle"))


TABLES = {
    "robust-vehicle": robust_vehicle_table,
    "robust-vehicle-shares": robust_vehicle_shares_table,
    "trained-under-failure": trained_under_failure_table,
    "robust-vehicle-curves": robust_vehicle_curves_table,
    "robust-vehicle-envelope": robust_vehicle_envelope_table,
}
