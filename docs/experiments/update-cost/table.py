"""The tables of the experiment ``update-cost``, rendered from its result file
(``bench/render.py`` fills each page's block of the same ID)."""

from __future__ import annotations

from bench.tables import md_table, result, source_of


def update_cost_table() -> str:
    """``docs/benchmarks.md``: ``bench/update_cost.py``, one gradient step of each algorithm at
    its recipe's networks and batch, against the two rooflines measured in the same run."""
    r = result("update-cost")["result"]
    rows = []
    for algo, a in r["algos"].items():
        nets = f"{'x'.join(map(str, a['actor']))} / {a['n_critics']} x {'x'.join(map(str, a['critic']))}"
        rows.append(
            [
                algo,
                nets,
                a["batch"],
                a["policy_delay"],
                f"{a['ms_per_update']:.3f}",
                f"{a['env_step_ms']:.3f}",
                f"{a['updates_per_step']:g}",
                f"{a['training_step_ms']:.3f}",
                f"{a['mflop_per_update']:.1f}",
                f"{a['gflops']:.1f}",
                f"{100 * a['share_of_peak']:.0f}%",
                f"{a['gemm_floor_ms']:.3f}",
                f"{100 * a['share_of_floor']:.0f}%",
            ]
        )
    header = [
        "algo",
        "actor / critics",
        "batch",
        "policy delay",
        "ms per gradient step",
        "env step, ms",
        "updates per env step",
        "training step, ms",
        "MFLOP per step",
        "GFLOP/s",
        f"of peak ({r['peak_gflops']:.0f} GFLOP/s)",
        "GEMM floor, ms",
        "floor / step",
    ]
    return md_table(header, rows, source_of("update-cost"))


TABLES = {
    "update-cost": update_cost_table,
}
