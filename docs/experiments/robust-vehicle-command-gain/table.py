"""The tables of the experiment ``robust-vehicle-command-gain``, rendered from its result file
(``bench/render.py`` fills each page's block of the same ID)."""

from __future__ import annotations

from bench.tables import CONDITION_NAMES, judged, md_table, recipe_label, result, source_of


def robust_vehicle_command_gain_table() -> str:
    """``bench/command_gain.py``: per recipe, the gain chosen on validation queries, the medium
    test queries nominal at the gain 1 and at it, and what it costs on easy test queries."""
    r = result("robust-vehicle-command-gain")["result"]
    names = result("robust-vehicle")["result"]  # the same recipes, with their budgets
    rows = []
    for label, recipe in r["recipes"].items():
        gain = recipe["chosen_gain"]
        plain, slow = recipe["gain 1"], recipe[f"gain {gain:g}"]
        validation = [recipe["validation"][str(float(g))]["overshoot"] for g in (1, gain)]
        easy = [
            f"{plain['easy'][c]['ok_sum']['median']:.1f} / {slow['easy'][c]['ok_sum']['median']:.1f}"
            for c in plain["easy"]
        ]
        rows.append(
            [
                recipe_label(names, label),
                f"{gain:g}",
                f"{validation[0]:.2f} / {validation[1]:.2f}",
                judged(plain["medium"]["nominal"]),
                judged(slow["medium"]["nominal"]),
                *easy,
            ]
        )
    pid2 = r["pid2"]
    conditions = list(pid2["easy"])
    rows.append(
        [
            "PID2",
            "",
            f"{r['pid2_validation']['overshoot']:.2f}",
            judged(pid2["medium"]["nominal"]),
            "",
            *(f"{pid2['easy'][c]['ok_sum']:.1f}" for c in conditions),
        ]
    )
    header = [
        "recipe",
        "gain",
        "validation, medium, nominal: OK overshoot at 1 / at the gain",
        "medium test queries, nominal, gain 1",
        "the same at the gain",
        *(f"easy, {CONDITION_NAMES.get(c, c)}: OK sum at 1 / at the gain" for c in conditions),
    ]
    note = (
        f"Gain: {r['selection']}, of {', '.join(f'{g:g}' for g in r['gains'])}. Test queries seed "
        f"{r['test_seed']}; medians of 5 seeds. "
    )
    return md_table(header, rows, note + source_of("robust-vehicle-command-gain"))


TABLES = {
    "robust-vehicle-command-gain": robust_vehicle_command_gain_table,
}
