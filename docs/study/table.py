"""The study's tables: each finished bracket's trials and bill, and the store at its scale."""

from __future__ import annotations

import json

from bench.tables import ROOT, md_table


def finished_brackets() -> list[dict]:
    """Every finished bracket of the study (``docs/study/*.bracket.json``, ``bench/bracket.py``)."""
    return [json.loads(p.read_text()) for p in sorted((ROOT / "docs" / "study").glob("*.bracket.json"))]


def brackets_source(kept: list[dict]) -> str:
    beside = "; ".join(f"{b['bracket']}: {b['beside']}" for b in kept)
    return (
        f"Source: `docs/study/*.bracket.json`; `python -m bench.bracket OUT --time TIME`. Beside: {beside}."
    )


def study_brackets_table() -> str:
    """``docs/paper.md``: each finished bracket's trials and bill, and its record's size."""
    kept, rows = finished_brackets(), []
    for b in kept:
        r = b["result"]
        states = ", ".join(f"{n} {state}" for state, n in sorted(r["by_status"].items()))
        record = ROOT / "docs" / "study" / f"{b['bracket']}.record.zip"
        rows.append(
            [
                f"`{b['bracket']}`",
                f"{r['trials']} ({states})",
                f"{r['train_cpu_s']:,.0f}",
                f"{r['eval_s']:,.0f}",
                f"{r['driver_cpu_s']:,.0f}",
                f"{r['wall_s']:,.0f}",
                f"{r['asha_share_measured']:.3f}",
                f"{record.stat().st_size / 1e6:.2f}" if record.exists() else "-",
            ]
        )
    header = [
        "bracket",
        "trials",
        "train CPU-s",
        "eval s",
        "driver CPU-s",
        "wall s",
        "ASHA share",
        "record MB",
    ]
    return md_table(header, rows, brackets_source(kept))


def study_scale_table() -> str:
    """``docs/benchmarks.md``: the store at the study's real scale, per finished bracket."""
    kept, rows = finished_brackets(), []
    for b in kept:
        r = b["result"]
        rows.append(
            [
                f"`{b['bracket']}`",
                r["trials"],
                f"{r['duckdb_mb']:.1f} / {r['parquet_mb']:.1f}",
                f"{1000 * r['ingest_s_first20_median']:.0f} / {1000 * r['ingest_s_last20_median']:.0f}",
                f"{r['driver_rss_mb_max']:,.0f}",
                f"{r['disk_per_trial_mb_median']:.2f} / {r['disk_per_trial_mb_max']:.1f}",
            ]
        )
    header = [
        "bracket",
        "trials",
        "DuckDB / Parquet MB",
        "ingest ms, first 20 / last 20 (median)",
        "driver peak MB",
        "disk per trial MB, median / max",
    ]
    return md_table(header, rows, brackets_source(kept))


TABLES = {
    "study-brackets": study_brackets_table,
    "study-scale": study_scale_table,
}
