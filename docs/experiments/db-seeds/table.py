"""The table of the experiment ``db-seeds``: the report over a held-out seed study's shape."""

from __future__ import annotations

from bench.tables import md_table, result, source_of


def db_seeds_table() -> str:
    """``docs/benchmarks.md``: 320 seeds x 30 checkpoints x 2 conditions, reported."""
    r = result("db-seeds")["result"]
    rows = [
        ["evaluations / episode rows", f"{r['evaluations']:,} / {r['episodes']:,}", ""],
        ["`sweep report --format json`, the command", f"{r['report_cli_s']:.2f} s", "<= 2 s"],
        ["the same report in process", f"{r['report_s']:.2f} s", ""],
        ["the dashboard's experiment", f"{r['dashboard_s']:.2f} s", ""],
        [
            "full ingest / no-op / one checkpoint",
            f"{r['full_ingest_s']} / {r['noop_ingest_s']} / {r['checkpoint_ingest_s']} s",
            "",
        ],
        ["DuckDB / Parquet MB", f"{r['db_mb']} / {r['parquet_mb']}", ""],
    ]
    return md_table(["the held-out seed study", "measured", "target"], rows, source_of("db-seeds"))


TABLES = {"db-seeds": db_seeds_table}
