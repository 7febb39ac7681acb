"""Helpers shared by the benchmark scripts: timing and the one-JSON-line report."""

from __future__ import annotations

import json
import time
from collections.abc import Callable


def best_of(fn: Callable[[], object], repeats: int = 5) -> float:
    """The fastest of ``repeats`` wall-clock timings of fn(), in seconds."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def report(result: dict, as_json: bool) -> None:
    """Print the figures (unless as_json), then one JSON object as the last line."""
    if not as_json:
        width = max(map(len, result))
        for key, value in result.items():
            print(f"{key:>{width}}: {value}")
    print(json.dumps(result))
