"""The tables of the experiment ``cpu-binding``, rendered from its result file
(``bench/render.py`` fills each page's block of the same ID)."""

from __future__ import annotations

from bench.tables import md_table, result, source_of


def cpu_binding_table() -> str:
    """``docs/bill.md``: ``bench/cpu_binding.py``, a trial's training bound to a CPU of its own
    and unbound, by turns, as many at once as a sweep runs here."""
    r = result("cpu-binding")["result"]
    rows = [
        [
            kind,
            f"{r[kind]['cpu_s']:.2f}",
            f"{r[kind]['wall_s']:.2f}",
            f"{r[kind]['threads']:g}",
        ]
        for kind in ("bound", "unbound")
    ]
    rows.append(
        [
            "unbound over bound (median of the pairs)",
            f"{r['unbound_over_bound_cpu_s']:.3f}",
            f"{r['unbound_over_bound_wall_s']:.3f}",
            "same parameters" if r["same_parameters"] else "parameters differ",
        ]
    )
    hyper = ", ".join(f"{k} {v}" for k, v in r["hyperparams"].items())
    header = [
        f"{r['algo']} of `{r['grid']}`{' (' + hyper + ')' if hyper else ''}, {r['steps']:,} steps, "
        f"{r['concurrent']} at once, {r['repeats']} turns",
        "training CPU-s",
        "training wall s",
        "threads",
    ]
    return md_table(header, rows, source_of("cpu-binding"))


TABLES = {
    "cpu-binding": cpu_binding_table,
}
