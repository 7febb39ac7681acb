"""The tables of the experiment ``rate-binding``, rendered from its result file
(``bench/render.py`` fills each page's block of the same ID)."""

from __future__ import annotations

from bench.tables import md_table, result, source_of


def rate_binding_table() -> str:
    """The dry run's rate bound to one CPU over unbound, per algorithm: the median of 3 pairs."""
    r = result("rate-binding")["result"]["bound_over_unbound"]
    rows = [[algo.upper(), f"{ratio:.2f}"] for algo, ratio in r.items()]
    header = ["algorithm", "steps per CPU-second, bound over unbound (median of 3 pairs)"]
    return md_table(header, rows, source_of("rate-binding"))


TABLES = {
    "rate-binding": rate_binding_table,
}
