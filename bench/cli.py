"""Benchmark of the CLI's cold start: whole processes, median of 5 after a warm-up, against
``python -c pass``. Builds a one-trial out dir (PID2, no training) for the report and the
status.

Usage: ``python -m bench.cli [--json]``; the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.common import report

SWEEP = [sys.executable, "-m", "quadsweep"]


def cold_start(cmd: list[str], repeats: int = 5) -> float:
    """Median wall time of ``cmd`` as a new process, after one warm-up run."""
    subprocess.run(cmd, check=True, capture_output=True)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def imports_torch(cmd: list[str]) -> bool:
    """Whether the command imports torch (``python -X importtime`` lists every import)."""
    proc = subprocess.run([sys.executable, "-X", "importtime", *cmd[1:]], capture_output=True, text=True)
    return any(line.split("|")[-1].strip() == "torch" for line in proc.stderr.splitlines())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(dir=Path(__file__).resolve().parent) as tmp:
        out = Path(tmp) / "pid2"
        subprocess.run(
            [*SWEEP, "train", "--algo", "pid2", "--queries", "20", "--out", str(out)],
            check=True,
            capture_output=True,
        )
        commands = {
            "help": [*SWEEP, "--help"],
            "evaluate_pid2_json": [*SWEEP, "evaluate", "--controller", "pid2", "--json"],
            "report_json": [*SWEEP, "report", str(out), "--format", "json"],
            "status": [*SWEEP, "status", str(out)],
        }
        baseline = cold_start([sys.executable, "-c", "pass"])
        result = {"python_pass_s": round(baseline, 3)}
        for name, cmd in commands.items():
            result[f"{name}_s"] = round(cold_start(cmd), 3)
        for name in ("evaluate_pid2_json", "report_json"):
            result[f"{name}_imports_torch"] = imports_torch(commands[name])
    report(result, args.json)


if __name__ == "__main__":
    main()
