"""The dry run's measured costs, kept per machine so that the same grid is priced the same on
every dry run (``sweep run --dry-run``; ``--remeasure`` times them again).

A measurement on the spot (a few seconds of training) moves with the machine's own drift:
three fresh dry runs a minute apart gave -7% / +11% around their mean on this project's
2-core machine. Kept, the first measurement prices every later dry run of that work on that
machine, and the dry run says when it was taken.

One JSON file, ``$QUADSWEEP_CACHE_DIR/rates.json`` (default
``${XDG_CACHE_HOME:-~/.cache}/quadsweep``), an object of entries:

| key | the sha256 (16 hex) of the machine, versions (package, model, SBX recipe, step, method), the work |
| value | ``{"value": float, "what": str, "measured_at": "YYYY-MM-DD HH:MM UTC"}`` |

The machine is its host name, CPU model and CPU count; the work is what costs the time: for a
training rate the trial spec without its seed, budget, checkpoints and evaluation; for an
evaluation the evaluation spec, condition and model. Another machine, version or network
is another key, so it is measured again. Written to a temporary name and renamed; two dry
runs at once may each measure, and the last to write keeps its figure.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import platform
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, NamedTuple

from quadsweep.pipeline.spec import MODEL_VERSION, SBX_RECIPE, SBX_STEP_COST, TrialSpec, package_version
from quadsweep.store.outdir import user_cache
from quadsweep.store.results import write_text_atomic

# How a rate is measured (quadsweep.sweep.estimate.measure_rate): with every thread bound to one
# CPU, as a one-CPU trial runs (unbound, the idle core is billed too: bench/rate_binding.py),
# an off-policy rate after its first steps' cost has settled (estimate.measurement_windows).
RATE_METHOD = 3


class Kept(NamedTuple):
    value: float
    measured_at: str  # YYYY-MM-DD HH:MM UTC


def cache_file() -> Path:
    return user_cache() / "rates.json"


@functools.cache  # read once per process, not once per key
def _machine() -> str:
    cpu = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        cpu = platform.processor()
    return f"{platform.node()}|{cpu}|{os.cpu_count()}"


def _key(kind: str, work: Any) -> str:
    text = json.dumps(
        [kind, _machine(), package_version(), MODEL_VERSION, SBX_RECIPE, SBX_STEP_COST, RATE_METHOD, work],
        sort_keys=True,
        default=str,
    )
    return hashlib.sha256(text.encode()).hexdigest()[:16]


SHORT_TRIAL = 10_000  # steps: a trial this short is timed on windows that fit in it (estimate.py)


def _training_work(spec: TrialSpec) -> dict:
    """The spec without what changes only how long a trial runs or how it is judged; a short
    trial's budget stays, since its rate is timed on windows that fit in it."""
    work = spec.to_dict()
    for name in ("seed", "total_steps", "checkpoints", "eval", "identity", "study"):
        work.pop(name, None)
    if spec.total_steps < SHORT_TRIAL:
        work["short_trial_steps"] = spec.total_steps
    return work


def training_key(spec: TrialSpec) -> str:
    """What a training rate depends on: :func:`_training_work`."""
    return _key("train", _training_work(spec))


def startup_key(spec: TrialSpec) -> str:
    """What a trial's start-up (its env, its model, the compile of its first updates) depends on."""
    return _key("startup", _training_work(spec))


def evaluation_key(spec: TrialSpec) -> str:
    """What one evaluation of ``spec`` depends on: its judging, its model, and for a learned
    trial its network's shape (for a baseline, PID2's)."""
    if spec.is_baseline:
        return _key("eval-pid2", [spec.to_dict()["eval"], spec.model])
    return _key("eval-net", [spec.to_dict()["eval"], spec.model, spec.obs, list(spec.layers)])


def _read() -> dict[str, dict]:
    try:
        data = json.loads(cache_file().read_text())
    except (OSError, ValueError):  # none yet, or unreadable: measure again and rewrite it
        return {}
    return data if isinstance(data, dict) else {}


def kept(key: str) -> Kept | None:
    entry = _read().get(key)
    if not isinstance(entry, dict) or not isinstance(entry.get("value"), int | float):
        return None
    return Kept(float(entry["value"]), str(entry.get("measured_at", "")))


def keep(key: str, value: float, what: str) -> Kept:
    """Record a measurement (a temporary file renamed over the old one)."""
    data = _read()
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    data[key] = {"value": value, "what": what, "measured_at": stamp}
    write_text_atomic(cache_file(), json.dumps(data, indent=1, sort_keys=True))
    return Kept(value, stamp)


def measured(key: str, what: str, measure, remeasure: bool = False) -> tuple[float, str]:
    """The kept figure for ``key`` (unless ``remeasure``), else ``measure()`` kept; with the
    words for the dry run's line."""
    if not remeasure and (hit := kept(key)) is not None:
        return hit.value, f"{what}, {hit.measured_at}, kept: --remeasure to time it again"
    return keep(key, float(measure()), what).value, what
