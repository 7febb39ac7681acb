"""Where the test suite's time goes: run ``make test``'s pytest with every test's duration
(or read the log of such a run), and sum the durations per test file, with the heaviest
tests; half the sum is the wall time two balanced processes could reach.

Usage: ``python -m bench.test_durations [--log FILE] [--json]``; without ``--log`` it runs
``pytest -n 2 --dist loadgroup --durations=0`` itself. The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import collections
import re
import subprocess
import sys
import time
from pathlib import Path

from bench.common import report

ROOT = Path(__file__).resolve().parent.parent
DURATION = re.compile(r"^([0-9.]+)s (call|setup|teardown)\s+(\S+)")
SUMMARY = re.compile(r"(\d+) passed(?:, (\d+) skipped)?(?:, (\d+) failed)?.* in ([0-9.]+)s")


def parse(text: str) -> dict:
    by_file: collections.Counter[str] = collections.Counter()
    tests: dict[str, float] = {}
    for line in text.splitlines():
        m = DURATION.match(line)
        if m:
            seconds, name = float(m.group(1)), m.group(3)
            by_file[name.split("::")[0].removeprefix("tests/")] += seconds
            tests[name] = tests.get(name, 0.0) + seconds
    found = SUMMARY.findall(text)
    passed, skipped, failed, wall = found[-1] if found else ("0", "0", "0", "0")
    total = sum(by_file.values())
    heaviest = sorted(tests.items(), key=lambda kv: -kv[1])[:10]
    return {
        "wall_s": float(wall),
        "passed": int(passed),
        "skipped": int(skipped or 0),
        "failed": int(failed or 0),
        "test_s_total": round(total, 1),
        "test_s_over_workers": round(total / 2, 1),
        "by_file_s": {f: round(s, 1) for f, s in by_file.most_common(12)},
        "heaviest_s": {n.removeprefix("tests/"): round(s, 1) for n, s in heaviest},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--log", type=Path, help="the output of a pytest run with --durations=0")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if args.log is not None:
        text = args.log.read_text()
    else:
        t0 = time.perf_counter()
        command = [sys.executable, "-m", "pytest", "-n", "2", "--dist", "loadgroup", "--durations=0"]
        command += ["-p", "no:cacheprovider"]
        text = subprocess.run(command, cwd=ROOT, capture_output=True, text=True).stdout
        print(f"ran the suite in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    found = parse(text)
    report(found, args.json)


if __name__ == "__main__":
    main()
