"""The tables of the experiment ``train-cost``, rendered from its result file
(``bench/render.py`` fills each page's block of the same ID)."""

from __future__ import annotations

from bench.tables import ROOT, md_table, result, source_of


def train_cost_table() -> str:
    """``docs/recipes.md``: ``bench/train_cost.py``, TD3's recipes trained in full by turns,
    bound, two at once: their training CPU side by side in one run."""
    import yaml

    r = result("train-cost")["result"]
    rows = []
    for name, g in r["grids"].items():
        path, _, trial = name.partition(":")
        grid = yaml.safe_load((ROOT / path).read_text())
        hyper = (grid.get("hyperparams") or {}).get(r["algo"], {})
        calls, per_call = hyper.get("train_freq", 1), hyper.get("gradient_steps", 1)
        batch = hyper.get("batch_size", 256)
        rows.append(
            [
                f"`{path}`" + (f" (trial `{trial}`)" if trial else ""),
                f"{g['steps'] // 1000}k",
                f"{per_call} every {calls}",
                batch,
                f"{g['cpu_s']:.1f}",
                ", ".join(f"{c:.0f}" for c in g["cpu_s_runs"]),
                f"{g['cpu_over_first']:.3f}",
            ]
        )
    header = [
        f"{r['algo']} recipe, {r['concurrent']} at once, {r['repeats']} turns",
        "steps",
        "updates",
        "batch",
        "training CPU-s (median)",
        "each run",
        "over the first (median of turns)",
    ]
    return md_table(header, rows, source_of("train-cost"))


TABLES = {
    "train-cost": train_cost_table,
}
