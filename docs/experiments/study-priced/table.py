"""The table of the experiment ``study-priced``: each bracket of the study priced by the dry
run, beside its bill, and where the gap comes from."""

from __future__ import annotations

from bench.tables import md_table, result, source_of


def study_priced_table() -> str:
    """``docs/paper.md``: the dry run's price of each bracket against what it measured."""
    r = result("study-priced")["result"]
    rows = [
        [
            f"`{b['bracket']}`",
            f"{b['priced_cpu_h_expected']:.2f}",
            f"{b['measured_cpu_h']:.2f}",
            f"{b['measured_over_priced']:.2f}",
            f"{b['rate_measured_over_model']:.2f}",
            f"{b['share_measured']:.3f} / {b['share_model']:.3f}",
            f"{b['eval_s_measured']:.2f} / {b['eval_s_priced']:.2f}",
        ]
        for b in r["brackets"]
    ]
    rows.append(
        [
            "**the whole**",
            f"{r['priced_cpu_h_expected']:.2f}",
            f"{r['measured_cpu_h']:.2f}",
            f"{r['measured_over_priced']:.2f}",
            "",
            "",
            "",
        ]
    )
    header = [
        "bracket",
        "priced CPU-h",
        "measured CPU-h",
        "measured / priced",
        "training: measured / model",
        "ASHA share: measured / model",
        "s per evaluation: measured / priced",
    ]
    return md_table(header, rows, source_of("study-priced"))


TABLES = {"study-priced": study_priced_table}
