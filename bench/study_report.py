"""The merged study at its real scale: the folder of its records (``docs/study``), read as a
user reads it. Each command runs once in a process of its own, its imports included, after
one untimed run that merges the records into the user's cache (a folder of records is
merged once per set of records):

- ``report_s``: ``sweep report docs/study --format json``;
- ``report_paper_s``: ``sweep report docs/study --paper --format json`` (the nine tables,
  on the test evaluations the records hold);
- ``status_s``: ``sweep status docs/study --json``;
- ``dashboard_first_page_s``: ``sweep dashboard docs/study`` from its start until its page
  and its ``/data`` answer over HTTP (what a browser asks for first);
- ``--out-dirs DIR...``: the same report on each bracket's own out dir, its rows against
  the rows of the records' report (the same trials give the same rows: ``rows_differing``);
- and the merged database's counts: trials by status and evaluations (a trial, and an
  evaluation of a trial's checkpoint under a condition, are each a primary key: the merge
  cannot hold one twice), and whether ``sweep status`` counts what the database holds.

Usage: ``python -m bench.study_report [--json] [--study DIR] [--out-dirs DIR ...]``; the last
line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import socket
import subprocess
import sys
import time
import urllib.parse
import urllib.request
from pathlib import Path

from bench.common import report
from bench.tables import ROOT
from quadsweep.dashboards.hiplot_app import experiment_uri
from quadsweep.store.database import open_readonly
from quadsweep.store.merge import readable_out

SWEEP = [sys.executable, "-m", "quadsweep"]


def timed_command(*args: str) -> tuple[float, str]:
    t0 = time.perf_counter()
    done = subprocess.run([*SWEEP, *args], capture_output=True, text=True, check=True)
    return time.perf_counter() - t0, done.stdout


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def dashboard_first_page(study: Path, merged: Path) -> float:
    """Seconds from ``sweep dashboard`` until its page and its data answer."""
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    data = f"{base}/data?uri={urllib.parse.quote(experiment_uri(merged))}"
    t0 = time.perf_counter()
    server = subprocess.Popen(
        [*SWEEP, "dashboard", str(study), "--port", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        while True:
            try:
                urllib.request.urlopen(base + "/", timeout=5).read()
                break
            except OSError:
                if server.poll() is not None or time.perf_counter() - t0 > 120:
                    raise RuntimeError("the dashboard did not answer") from None
                time.sleep(0.05)
        body = json.loads(urllib.request.urlopen(data, timeout=60).read())
        if "experiment" not in body:
            raise RuntimeError(f"the dashboard's data: {body}")
        return time.perf_counter() - t0
    finally:
        server.terminate()
        server.wait(timeout=30)


def counts(merged: Path) -> dict:
    con = open_readonly(merged)
    try:
        by_status = dict(con.execute("SELECT status, count(*) FROM trials GROUP BY 1 ORDER BY 1").fetchall())
        trials = con.execute("SELECT count(*), count(DISTINCT trial_id) FROM trials").fetchone()
        evaluations = con.execute("SELECT count(*) FROM evaluations").fetchone()[0]
    finally:
        con.close()
    return {
        "trials": trials[0],
        "distinct_trial_ids": trials[1],
        "by_status": by_status,
        "evaluations": evaluations,
    }


def paper_rows(target: Path) -> dict[tuple, dict]:
    """The rows of ``sweep report TARGET --paper``, by table, controller, condition, severity."""
    done = subprocess.run(
        [*SWEEP, "report", str(target), "--paper", "--format", "json"],
        capture_output=True,
        text=True,
        check=True,
    )
    tables = json.loads(done.stdout)["tables"]
    return {
        (name, r["controller"], r["condition"], r.get("severity")): r
        for name, rows in tables.items()
        for r in rows
        if r["source"] == "ours"
    }


def same_rows(study: Path, out_dirs: list[Path]) -> dict:
    """Each out dir's report rows against the records' report: compared, missing, differing."""
    ours = paper_rows(study)
    compared, missing, differing = 0, [], []
    for out in out_dirs:
        for key, row in paper_rows(out).items():
            theirs = ours.get(key)
            if theirs is None:
                missing.append(f"{out.name}: {key}")
                continue
            compared += 1
            numbers = [k for k, v in row.items() if isinstance(v, float)]
            if any(abs(row[k] - theirs[k]) > 1e-9 * max(1.0, abs(row[k])) for k in numbers):
                differing.append(f"{out.name}: {key}")
    return {"rows_compared": compared, "rows_missing": missing, "rows_differing": differing}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    parser.add_argument("--study", type=Path, default=ROOT / "docs" / "study")
    parser.add_argument("--out-dirs", type=Path, nargs="*", default=[], help="the brackets' own out dirs")
    args = parser.parse_args()
    study = args.study.resolve()
    merged = readable_out(study)  # the untimed first read: the merge into the cache
    result = {"records": len(list(study.glob("*.record.zip")))}
    result["records_mb"] = round(sum(p.stat().st_size for p in study.glob("*.record.zip")) / 1e6, 2)
    result.update(counts(merged))
    result["report_s"] = round(timed_command("report", str(study), "--format", "json")[0], 2)
    result["report_paper_s"] = round(timed_command("report", str(study), "--paper", "--format", "json")[0], 2)
    status_s, status = timed_command("status", str(study), "--json")
    result["status_s"] = round(status_s, 2)
    said = {k: n for k, n in json.loads(status)["counts"].items() if n}
    result["status_counts"] = said
    result["status_agrees"] = said == result["by_status"]
    result["dashboard_first_page_s"] = round(dashboard_first_page(study, merged), 2)
    if args.out_dirs:
        result.update(same_rows(study, args.out_dirs))
    report(result, args.json)


if __name__ == "__main__":
    main()
