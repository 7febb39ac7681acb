"""The tables of the experiment ``robust-vehicle-in-range``, rendered from its result file
(``bench/render.py`` fills each page's block of the same ID)."""

from __future__ import annotations

from bench.tables import judged, md_table, recipe_label, result, source_of


def robust_vehicle_in_range_table() -> str:
    """Under motor failure: every recipe and PID2 on the plain mixer, with the desaturating
    shift clipped to the action's range, and with the desaturating mixer."""
    runs = {
        "plain mixer": result("robust-vehicle")["result"],
        "the shift within the action's range": result("robust-vehicle-in-range")["result"],
        "`allocation: desaturate`": result("robust-vehicle-desaturate")["result"],
    }
    labels = list(runs["plain mixer"]["recipes"])
    rows = [
        [
            recipe_label(runs["plain mixer"], label),
            *(judged(run["recipes"][label]["motor_failure"]) for run in runs.values()),
        ]
        for label in labels
    ]
    rows.append(["PID2", *(judged(run["pid2"]["motor_failure"]) for run in runs.values())])
    sources = " ".join(source_of(n) for n in ("robust-vehicle-in-range", "robust-vehicle-desaturate"))
    return md_table(["under motor failure (0.2)", *runs], rows, sources)


TABLES = {
    "robust-vehicle-in-range": robust_vehicle_in_range_table,
}
