"""The paper's published tables, as data (``published_tables.json`` beside this module, with
its source): every row the paper gives, keyed by the paper's own table labels, for
``sweep report --compare-published`` and ``--paper``.

Columns in the paper's order (:data:`quadsweep.store.schema.METRICS`). All came from the
`original` model, the `published` STL parameters and 100 easy 20 s queries.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path
from typing import Any

DATA = Path(__file__).with_name("published_tables.json")


@functools.cache
def published() -> dict[str, Any]:
    """The whole data file: ``tables`` (label -> rows), ``not_given`` and ``partial`` (label ->
    why), ``columns`` and ``source``."""
    return json.loads(DATA.read_text())


def published_rows(label: str) -> list[dict[str, Any]]:
    """The rows the paper gives for one of its tables ([] where it gives none)."""
    return list(published()["tables"].get(label, []))


def _pid_rows() -> dict[tuple[str, str], tuple[float, ...]]:
    columns = published()["columns"]
    rows = published_rows("pidnnnominal") + published_rows("robustnonnominal")
    return {
        (r["controller"], r["tested_under"]): tuple(r[c] for c in columns)
        for r in rows
        if r["controller"].startswith("pid")
    }


# (pid, condition) -> the nine published columns
PUBLISHED_PID_ROWS: dict[tuple[str, str], tuple[float, ...]] = _pid_rows()
