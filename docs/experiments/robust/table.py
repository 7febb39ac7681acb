"""The tables of the experiment ``robust``, rendered from its result file
(``bench/render.py`` fills each page's block of the same ID)."""

from __future__ import annotations

from bench.tables import md_table, ok3, result, source_of


def robust_table() -> str:
    """The README's robust controllers, in the paper's layout."""
    t = result("robust")["result"]["table"]
    names = {"nominal": "nominal", "motor_failure": "motor failure (0.2)", "wind": "wind (3 m/s)"}
    rows = []
    for cond, row in t.items():
        cells = [ok3(row[k]) for k in ("nominal_trained", "wind_trained", "mixture", "pid2")]
        if cond == "wind":
            cells[1] = f"**{cells[1]}**"
        rows.append([names[cond], *cells])
    header = ["tested under", "trained nominal", "trained under wind (1.5 m/s)", "mixture of all three"]
    header.append("PID2")
    return md_table(header, rows, source_of("robust"))


TABLES = {
    "robust": robust_table,
}
