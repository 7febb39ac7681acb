"""The tables of the experiment ``modern-algos``, rendered from its result file
(``bench/render.py`` fills each page's block of the same ID)."""

from __future__ import annotations

import re

from bench.tables import EXPERIMENTS, NAMES, md_table, result, source_of, spread

MODERN = (
    "modern-algos",
    "modern-algos-fast",
    "modern-algos-long",
    "one-cpu-minute",
    "modern-algos-schedule",
    "td3-minute",
    "td3-minute-batch128",
    "td3-minute-192k",
    "td3-linear-penalty",
    "modern-algos-levers",
    "modern-algos-longer",
    "tqc-droq-longer",
    "tqc-droq-longest",
)


def modern_table() -> str:
    """``docs/recipes.md``: the algorithms since the paper beside TD3's and SAC's recipes,
    ``bench/quality.py`` on the grids of :data:`MODERN`:
    nominal, test queries, median [min, max] over seeds, the OK sum's IQM and 95% CI, the
    training CPU per seed, and whether the median reaches the paper's best rows."""
    import yaml

    rows = []
    for name in MODERN:
        r = result(name)["result"]
        grid = yaml.safe_load((EXPERIMENTS / name / "grid.yaml").read_text())
        for label, rec in r["recipes"].items():
            nominal = rec["nominal"]
            iqm, (lo, hi) = nominal["ok_sum"]["iqm"], nominal["ok_sum"]["iqm_ci"]
            algo = label.split()[0]
            budget = grid["total_steps"]
            steps = budget[algo] if isinstance(budget, dict) else budget
            hyper = (grid.get("hyperparams") or {}).get(algo, {})
            critic = "x".join(map(str, hyper.get("critic_layers", []))) or "64x64"
            calls, per_call = hyper.get("train_freq", 1), hyper.get("gradient_steps", 1)
            utd = per_call / calls
            grouped = f" ({per_call} every {calls})" if calls > 1 else ""
            lr = ", lr to 0" if grid.get("lr_schedule") == "linear" else ""
            penalty = float(re.search(r" overshoot ([\d.]+)", label).group(1))  # an axis, or the grid's
            shaped = f", penalty {penalty:g}" if penalty != 2.0 else ""
            if hyper.get("batch_size", 256) != 256:
                shaped += f", batch {hyper['batch_size']}"
            rows.append(
                [
                    f"{NAMES.get(algo, algo)}, critics {critic}, {steps // 1000}k steps, "
                    f"{utd:g} update{'' if utd == 1 else 's'} per step{grouped}{lr}{shaped} (`{name}`)",
                    spread(nominal["rise"]),
                    spread(nominal["offset"]),
                    spread(nominal["overshoot"]),
                    f"{iqm:.1f} [{lo:.1f}, {hi:.1f}]",
                    f"{rec['train_cpu_s_median']:.0f} [max {rec['train_cpu_s_max']:.0f}]",
                    ("both" if rec["reaches_paper_best"] else "SAC's" if rec["reaches_paper_sac"] else "no"),
                ]
            )
    header = [
        "recipe",
        "OK rise",
        "OK offset",
        "OK overshoot",
        "OK sum IQM [95% CI]",
        "training CPU-s per seed",
        "median >= the paper's best rows",
    ]
    sources = " ".join(source_of(n) for n in MODERN)
    return md_table(header, rows, sources)


TABLES = {
    "modern": modern_table,
}
