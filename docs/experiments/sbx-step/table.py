"""The tables of the experiment ``sbx-step``, rendered from its result file
(``bench/render.py`` fills each page's block of the same ID)."""

from __future__ import annotations

from bench.tables import md_table, result, source_of


def sbx_step_table() -> str:
    """Training steps per CPU-second of quadsweep's SBX policies over SBX's own, per algorithm."""
    r = result("sbx-step")["result"]["ours_over_sbx"]
    rows = [[algo.upper(), f"{ratio:.2f}"] for algo, ratio in r.items()]
    return md_table(
        ["algorithm", "steps per CPU-second, ours over SBX's (median of 3)"], rows, source_of("sbx-step")
    )


TABLES = {
    "sbx-step": sbx_step_table,
}
