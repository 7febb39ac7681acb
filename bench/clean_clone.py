"""``make test`` on a clean clone, install included: what a newcomer's first run costs.

Clones the repository's HEAD into an empty temporary directory, runs ``make install`` and
then ``make test`` (or ``--target test-all``, what CI runs) there, and reports the seconds of
each and the suite's counts (passed, skipped, failed, deselected) from pytest's last line.

Usage: ``python -m bench.clean_clone [--json] [--keep DIR] [--target T]``; the last line is
one JSON object.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.common import report

ROOT = Path(__file__).resolve().parent.parent


def timed(command: list[str], cwd: Path) -> tuple[float, str, int]:
    t0 = time.perf_counter()
    done = subprocess.run(command, cwd=cwd, capture_output=True, text=True)
    return time.perf_counter() - t0, done.stdout + done.stderr, done.returncode


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true", help="only the JSON line")
    parser.add_argument("--keep", type=Path, default=None, help="clone here and keep it")
    parser.add_argument("--target", default="test", choices=["test", "test-all"], help="the make target")
    args = parser.parse_args()
    root = args.keep or Path(tempfile.mkdtemp(prefix="clean-clone-"))
    clone = root / "repo"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
    commit = subprocess.run(
        ["git", "rev-parse", "--short=12", "HEAD"], cwd=clone, capture_output=True, text=True
    )
    install_s, _, rc = timed(["make", "install"], clone)
    if rc != 0:
        sys.exit("error: make install failed in the clone")
    test_s, output, rc = timed(["make", args.target], clone)
    counts = {k: 0 for k in ("passed", "skipped", "failed", "errors", "deselected")}
    last = [ln for ln in output.splitlines() if re.search(r"\d+ (passed|failed)", ln)]
    for n, word in re.findall(r"(\d+) (passed|skipped|failed|errors?)", last[-1] if last else ""):
        counts["errors" if word.startswith("error") else word] = int(n)
    if found := re.search(r"(\d+) deselected", output):  # pytest-xdist says it before the last line
        counts["deselected"] = int(found.group(1))
    result = {
        "commit": commit.stdout.strip(),
        "target": args.target,
        "install_s": round(install_s, 1),
        "test_s": round(test_s, 1),
        "total_min": round((install_s + test_s) / 60, 1),
        **counts,
        "exit": rc,
    }
    report(result, args.json)


if __name__ == "__main__":
    main()
