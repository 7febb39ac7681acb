"""The tables of the experiment ``utd``, rendered from its result file
(``bench/render.py`` fills each page's block of the same ID)."""

from __future__ import annotations

from bench.tables import md_table, result, source_of


def utd_table() -> str:
    """Per algorithm: the OK sum and training CPU-s per seed at each update ratio (batch 256) and
    each batch (1 update per step), medians of the seeds; settings compared within one run."""
    r = result("utd")["result"]
    updates, batch = r["updates_per_step_at_256"], r["batch_at_1_update"]
    rows = []
    for algo in ("td3", "sac"):
        for ratio, ok, cpu in zip(
            updates["ratios"], updates[algo]["ok_sum"], updates[algo]["train_cpu_s"], strict=True
        ):
            rows.append([algo.upper(), f"{ratio} update per step, batch 256", ok, cpu, "the first run"])
        for size, ok, cpu in zip(
            batch["batch"], batch[algo]["ok_sum"], batch[algo]["train_cpu_s"], strict=True
        ):
            rows.append([algo.upper(), f"1 update per step, batch {size}", ok, cpu, "the batch run"])
    header = [
        "algorithm",
        "setting",
        f"OK sum (median of {r['seeds']} seeds)",
        "training CPU-s per seed",
        "run",
    ]
    return md_table(header, rows, source_of("utd"))


TABLES = {
    "utd": utd_table,
}
