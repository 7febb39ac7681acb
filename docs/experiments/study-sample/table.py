"""The tables of the experiment ``study-sample``, rendered from its result file
(``bench/render.py`` fills each page's block of the same ID)."""

from __future__ import annotations

from bench.tables import md_table, ok3, result, source_of


def study_sample_table() -> str:
    """The sample's size, its projection of the whole study and its best network."""
    r = result("study-sample")["result"]
    lo, hi = r["projected_cpu_h_ci95"]
    raw_lo, raw_hi = r["raw_cpu_h_ci95"]
    rows = [
        ["configurations; the sample's share", f"{r['configurations']}; {r['sample_share']:g}"],
        ["learned trials sampled", r["learned_trials"]],
        [
            "the whole study projected, CPU-hours (95% bootstrap interval)",
            f"**{r['projected_cpu_h']} [{lo}, {hi}]**",
        ],
        [
            "the same before correcting ASHA's share for the population",
            f"{r['raw_cpu_h']} [{raw_lo}, {raw_hi}]",
        ],
        ["the paper's study, CPU-hours", f"{r['paper_cpu_h']:,}"],
        [f"the sample's best, {r['best']['trial']}: OK rise / offset / overshoot", ok3(r["best"])],
    ]
    return md_table(["`bench/study.py`, its last run", "measured"], rows, source_of("study-sample"))


TABLES = {
    "study-sample": study_sample_table,
}
