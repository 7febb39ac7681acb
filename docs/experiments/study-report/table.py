"""The table of the experiment ``study-report``: the study's folder of records read as a user
reads it, beside each goal."""

from __future__ import annotations

from bench.tables import md_table, result, source_of


def study_report_table() -> str:
    """``docs/benchmarks.md``: the merged study's size, its reports, its status and its dashboard."""
    r = result("study-report")["result"]
    states = ", ".join(f"{n} {s}" for s, n in sorted(r["by_status"].items()))
    rows = [
        ["records, the whole study", f"{r['records']} records, {r['records_mb']:.2f} MB", "<= 25 MB"],
        [
            "trials merged (distinct ids); evaluations",
            f"{r['trials']} ({states}); {r['evaluations']:,}",
            "322, 0 failed",
        ],
        ["`sweep status` counts what the database holds", "yes" if r["status_agrees"] else "no", "yes"],
        ["`sweep report docs/study --format json`", f"{r['report_s']:.2f} s", "<= 2 s"],
        [
            "`sweep report docs/study --paper --format json` (the nine tables)",
            f"{r['report_paper_s']:.2f} s",
            "<= 10 s",
        ],
        ["`sweep status docs/study --json`", f"{r['status_s']:.2f} s", ""],
        [
            "the paper's report on each bracket's own out dir against the records'",
            f"{r['rows_compared']} rows, {len(r['rows_differing'])} differ, {len(r['rows_missing'])} missing",
            "0 differ",
        ],
        [
            "`sweep dashboard docs/study`: its page and data served",
            f"{r['dashboard_first_page_s']:.2f} s",
            "<= 5 s",
        ],
    ]
    return md_table(
        ["the study's records (`docs/study`)", "measured", "target"], rows, source_of("study-report")
    )


TABLES = {"study-report": study_report_table}
