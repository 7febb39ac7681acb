"""Record one benchmark's result: run it, keep its last line (the ``--json`` object) in
``docs/experiments/<name>/result.json`` with where it came from. The docs' tables are rendered from
these files (``bench/render.py``), so that a figure is stated once.

Usage: ``python -m bench.record NAME [--beside TEXT] -- python -m bench.X.py --json ...``

The file holds ``result`` (the benchmark's object) and its provenance: the command, the
commit and the tracked files changed since it (``changed``, ``dirty`` if any; the docs and
the result files are not among them), the time, the machine's CPUs and load before the run, and
``beside``: what else ran on the machine meanwhile (its figures in CPU-seconds are fair
beside other work; its wall-clock figures are not).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXPERIMENTS = ROOT / "docs" / "experiments"


def _git(*args: str) -> str:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True).stdout.strip()


def changed_sources(paths: list[str]) -> list[str]:
    """The changed tracked files that can move a figure: the code and the grids (an
    experiment's frozen grid among them). The docs cannot, and a result file is what a
    benchmark wrote: a record written just before this one does not make it dirty."""
    kept = [p for p in paths if p and not p.endswith(".md")]
    return [p for p in kept if not p.startswith("docs/") or p.endswith("/grid.yaml")]


def provenance(command: list[str], beside: str) -> dict:
    changed = changed_sources(_git("diff", "--name-only", "HEAD").splitlines())
    return {
        "provenance": "measured",
        "command": " ".join(command),
        "commit": _git("rev-parse", "--short=12", "HEAD"),
        "dirty": bool(changed),
        "changed": changed,
        "recorded": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "cpus": os.cpu_count(),
        "load_before": round(os.getloadavg()[0], 2),
        "beside": beside,
    }


def write_result(name: str, record: dict) -> Path:
    path = EXPERIMENTS / name / "result.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(record, indent=1, sort_keys=False) + "\n")
    tmp.replace(path)
    return path


def main() -> None:
    if "--" not in sys.argv:
        sys.exit("usage: python -m bench.record NAME [--beside TEXT] -- COMMAND ...")
    split = sys.argv.index("--")
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("name", help="the experiment's name: docs/experiments/NAME/result.json")
    parser.add_argument("--beside", default="nothing", help="what else ran on the machine meanwhile")
    args = parser.parse_args(sys.argv[1:split])
    command = sys.argv[split + 1 :]
    record = provenance(command, args.beside)
    run = subprocess.run(command, cwd=ROOT, stdout=subprocess.PIPE, text=True)
    sys.stdout.write(run.stdout)
    if run.returncode != 0:
        sys.exit(f"error: {command[0]} exited {run.returncode}; nothing recorded")
    lines = [ln for ln in run.stdout.splitlines() if ln.strip()]
    try:
        result = json.loads(lines[-1])
    except (IndexError, json.JSONDecodeError):
        sys.exit("error: the benchmark's last line is not a JSON object; nothing recorded")
    record["finished"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    record["result"] = result
    print(f"recorded {write_result(args.name, record).relative_to(ROOT)}", file=sys.stderr)


if __name__ == "__main__":
    main()
