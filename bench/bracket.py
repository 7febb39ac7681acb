"""One finished bracket of the study (``sweep run grids/paper-fast.yaml --only ...``), measured
from its out dir: what it cost and how the store scaled, before the out dir can be lost.

- **Bill.** Training CPU-seconds (the trials' ``train_cpu_s``), evaluation seconds (each
  validation evaluation's simulation and STL time, on one core), the driver's CPU-seconds
  and wall time and peak memory (``--time``: GNU time's ``-v`` output for the ``sweep run``;
  each resume of the bracket adds one file), and the share of checkpoints that ASHA let
  through (evaluated checkpoints over the bracket's trials' checkpoints).
- **Scale.** The DuckDB file against the Parquet under ``results/``; ingest seconds per
  checkpoint at the start and the end of the bracket (median of the first and last 20 of
  ``driver.jsonl``); the driver's resident memory; disk per trial (results and training
  files).

Usage: ``python -m bench.bracket OUT --time FILE [--time FILE ...] [--json] [--write PATH
--bracket NAME --beside TEXT]``; the last line is one JSON object. ``--write`` keeps it in
``PATH`` (``docs/study/<bracket>.bracket.json``) with its provenance and no machine path.
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import time
from pathlib import Path

from bench.common import report
from quadsweep.store.database import open_readonly
from quadsweep.store.outdir import OutDir


def gnu_time(path: Path) -> dict:
    """User+system CPU-seconds, wall seconds and peak resident MB of a ``/usr/bin/time -v`` file."""
    text = path.read_text()

    def field(name: str) -> str:
        return re.search(rf"{re.escape(name)}: (.+)", text).group(1).strip()

    h_m_s = [float(x) for x in field("Elapsed (wall clock) time (h:mm:ss or m:ss)").split(":")]
    wall = sum(v * 60**i for i, v in enumerate(reversed(h_m_s)))
    cpu = float(field("User time (seconds)")) + float(field("System time (seconds)"))
    return {
        "cpu_s": cpu,
        "wall_s": wall,
        "max_rss_mb": float(field("Maximum resident set size (kbytes)")) / 1024,
    }


def tree_bytes(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file()) if path.is_dir() else 0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("out", type=Path)
    parser.add_argument("--time", type=Path, action="append", default=[], help="GNU time -v output")
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    parser.add_argument("--write", type=Path, default=None, help="keep the result here, with its provenance")
    parser.add_argument("--bracket", default="", help="the bracket's name (its --only)")
    parser.add_argument("--beside", default="nothing", help="what else ran on the machine meanwhile")
    args = parser.parse_args()
    od = OutDir(args.out)
    con = open_readonly(od.root)
    try:
        every = con.execute("SELECT trial_id, status, train_cpu_s, checkpoints, algo FROM trials").fetchall()
        # a network bracket's out dir may hold the PIDs' merged record: they are not its bill
        trials = [t for t in every if t[4] not in ("pid1", "pid2")] or every
        ids = {t[0] for t in trials}
        steps = con.execute(
            "SELECT trial_id, sum(simulate_s + stl_s), count(DISTINCT checkpoint_step) FROM evaluations "
            "GROUP BY trial_id"
        ).fetchall()
        evals = (sum(s[1] for s in steps if s[0] in ids), sum(s[2] for s in steps if s[0] in ids))
    finally:
        con.close()
    runs = [gnu_time(p) for p in args.time]
    ingests = [json.loads(line) for line in od.driver_log.read_text().splitlines() if '"ingest"' in line]
    seconds = [e["seconds"] for e in ingests]
    rss = [e["rss_mb"] for e in ingests]
    parquet = sum(p.stat().st_size for p in od.results.rglob("*.parquet"))
    per_trial = [tree_bytes(od.result_dir(t)) + tree_bytes(od.trial_dir(t)) for t in ids]
    by_status: dict[str, int] = {}
    for t in trials:
        by_status[t[1]] = by_status.get(t[1], 0) + 1
    result = {
        "trials": len(trials),
        "by_status": by_status,
        "train_cpu_s": round(sum(t[2] or 0.0 for t in trials), 1),
        "eval_s": round(evals[0] or 0.0, 1),
        "driver_cpu_s": round(sum(r["cpu_s"] for r in runs), 1),
        "wall_s": round(sum(r["wall_s"] for r in runs), 1),
        "runs": len(runs),
        "checkpoints_evaluated": evals[1],
        "checkpoints_planned": sum(t[3] for t in trials),
        "asha_share_measured": round(evals[1] / max(1, sum(t[3] for t in trials)), 3),
        "duckdb_mb": round(od.database.stat().st_size / 1e6, 2),
        "parquet_mb": round(parquet / 1e6, 2),
        "ingest_s_first20_median": round(statistics.median(seconds[:20]), 4) if seconds else None,
        "ingest_s_last20_median": round(statistics.median(seconds[-20:]), 4) if seconds else None,
        "ingests": len(seconds),
        "driver_rss_mb_max": round(max([*rss, *(r["max_rss_mb"] for r in runs)], default=0.0), 1),
        "disk_per_trial_mb_median": round(statistics.median(per_trial) / 1e6, 3) if per_trial else None,
        "disk_per_trial_mb_max": round(max(per_trial) / 1e6, 3) if per_trial else None,
    }
    report(result, args.json)
    if args.write is not None:
        kept = {
            "bracket": args.bracket,
            "command": "python -m bench.bracket OUT " + " ".join("--time TIME" for _ in args.time),
            "recorded": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "beside": args.beside,
            "result": result,
        }
        args.write.write_text(json.dumps(kept, indent=1) + "\n")


if __name__ == "__main__":
    main()
